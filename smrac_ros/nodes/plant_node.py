"""plant_node: the simulated airplane and the only clock master.

Publishes /clock and /aircraft/{attitude, body_rates, air_data, state} for step k, then waits for
/controller/surfaces stamped t_k before integrating to t_k+1.
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Empty, Float64MultiArray, UInt64

from smrac_ros.ros.conversions import STATE_LAYOUT, labelled_array, stamp_ns, time_msg, vector3_stamped, vector3_to_array
from smrac_ros.ros.lockstep import LOCKSTEP_QOS, LockstepNode, run_node
from smrac_ros.sim.build import build


RECORDER_WINDOW = 50        # steps; below the depth (100) of every topic's reliable history


class PlantNode(LockstepNode):
    """Clock master: step k -> k+1 only after the command stamped t_k."""

    def __init__(self, **kw) -> None:
        super().__init__("plant_node", **kw)
        self.objects = build(self.scenario)
        self.plant = self.objects.plant
        self.dt = self.dt_ns * 1e-9
        q = LOCKSTEP_QOS
        self.pub_clock = self.create_publisher(Clock, "/clock", q)
        self.pub_att = self.create_publisher(Vector3Stamped, "/aircraft/attitude", q)
        self.pub_rates = self.create_publisher(Vector3Stamped, "/aircraft/body_rates", q)
        self.pub_air = self.create_publisher(Vector3Stamped, "/aircraft/air_data", q)
        self.pub_state = self.create_publisher(Float64MultiArray, "/aircraft/state", q)
        self.create_subscription(Vector3Stamped, "/controller/surfaces", self._on_surfaces, q)
        self.k = 0
        self.started = False
        self.recorders_ready = 0
        self.create_subscription(Empty, "/smrac/recorder_ready", self._on_recorder_ready, q)
        # Flow control: stay at most RECORDER_WINDOW steps ahead of the slowest recorder, so a
        # recorder that lags never loses a message off the publishers' depth-100 history.
        self.recorded_through = -1
        self.create_subscription(UInt64, "/smrac/recorder_progress", self._on_recorder_progress, q)
        self._held = False
        # publishers and the peers they need before step 0 (plus the recorders)
        self._needs = {"clock": (self.pub_clock, 1), "state": (self.pub_state, 1)}
        self.progress("controller_node and reference_node (discovery)", startup=True)
        self._start_timer = self.create_timer(0.02, self._try_start, clock=self._wall)

    def _on_recorder_ready(self, _msg) -> None:
        self.recorders_ready += 1

    def _recorders_behind(self) -> bool:
        """True when step k would run more than RECORDER_WINDOW steps ahead of the recorder.

        Follows the progress reports on /smrac/recorder_progress (run_all's one recorder; with
        several, the most advanced report is followed).
        """
        if self.scenario["ros.expected_recorders"] == 0:
            return False
        return self.k - self.recorded_through > RECORDER_WINDOW

    def _on_recorder_progress(self, msg) -> None:
        self.recorded_through = max(self.recorded_through, int(msg.data))
        if self._held and not self._recorders_behind():
            self._held = False
            self._publish_step()

    def _try_start(self) -> None:
        if self.started:
            return
        recorders = self.scenario["ros.expected_recorders"]
        missing = []
        if self.count_publishers("/controller/surfaces") < 1:
            missing.append("controller_node (/controller/surfaces)")
        if self.count_publishers("/reference/state") < 1:
            missing.append("reference_node (/reference/state)")
        if not self.publishers_matched(self._needs):
            missing.append("subscribers of /clock and /aircraft/state")
        if self.recorders_ready < recorders:
            missing.append(f"{recorders} recorder(s) on /smrac/recorder_ready (ros.expected_recorders)")
        if missing:
            self._waiting_for = ", ".join(missing)     # named by the startup watchdog if it fires
            return
        self.started = True
        self._start_timer.cancel()
        self._publish_step()

    def _publish_step(self) -> None:
        t_ns = self.k * self.dt_ns
        x = self.plant.x
        self.pub_clock.publish(Clock(clock=time_msg(t_ns)))
        self.pub_att.publish(vector3_stamped(t_ns, "world_euler", x[0:3]))
        self.pub_rates.publish(vector3_stamped(t_ns, "body_stability", x[3:6]))
        self.pub_air.publish(vector3_stamped(t_ns, "air_data", [x[6], x[7], self.objects.truth.airspeed]))
        self.pub_state.publish(labelled_array(STATE_LAYOUT, t_ns, list(x) + list(self.plant.surfaces)))
        self.progress("controller_node on /controller/surfaces")

    def _on_surfaces(self, msg: Vector3Stamped) -> None:
        if not self.started or self.finished:
            return
        t_ns = stamp_ns(msg.header.stamp)
        expected = self.k * self.dt_ns
        if t_ns != expected:
            self.get_logger().error(f"/controller/surfaces: stamp {t_ns} ns refused (expected {expected} ns)")
            return
        u = vector3_to_array(msg)
        if not all(map(math.isfinite, u)):
            self.get_logger().error(f"/controller/surfaces: non-finite command {list(u)} refused")
            return
        if self.k >= self.steps:
            self.plant.actuate(u, self.dt)
            self.finished = True
            return
        self.plant.step(u, self.dt)
        self.k += 1
        if self._recorders_behind():
            self._held = True
            self.progress("the recorder on /smrac/recorder_progress")
            return
        self._publish_step()


def main(args=None) -> int:
    return run_node(PlantNode, "plant_node", args)


if __name__ == "__main__":
    sys.exit(main())
