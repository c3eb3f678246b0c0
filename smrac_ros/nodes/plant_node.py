"""plant_node: the simulated airplane and the only clock master.

Publishes /clock and /aircraft/{attitude, body_rates, air_data, state, truth} for step k, then
waits for /controller/surfaces stamped t_k; on it, publishes /clock(t_k+1), integrates to t_k+1 and
publishes the aircraft topics of step k+1. /aircraft/state and the three Vector3Stamped topics
carry what the sensors measure (``sensors.*``: noise, bias, latency; by default the truth itself),
/aircraft/truth the true state, which records and metrics are taken on.

With ``plant.real_time_factor`` > 0 (``run_all --real-time``) it runs free instead: a wall-clock
timer paces the steps at that multiple of real time, each step publishes /clock(t_k) and the
aircraft topics and then integrates with the latest command (best-effort, from anyone; the trim
surfaces of the nominal reference until the first arrives). The controller and the reference then
run in timer mode on that /clock.
Another system of the class (``system.name: spacecraft``, or ``system.module: package.module:factory``)
gets its own node from the same executable, on topics named after its labels
(``smrac_ros.nodes.system_nodes``; the manual's "The node stack and its topics").
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String, UInt64

from smrac_ros.aircraft.plant import PlantFailure
from smrac_ros.ros import diagnostics
from smrac_ros.ros.cdr import CdrError, decode_vector3_stamped, encode_clock
from smrac_ros.ros.conversions import WIRE
from smrac_ros.ros.lockstep import (LATEST_QOS, LOCKSTEP_QOS, READY_QOS, READY_TOPIC, LockstepNode, parse_ready,
                                    run_node)
from smrac_ros.aircraft.build import build


RECORDER_WINDOW = 50        # steps; below the depth (100) of every topic's reliable history


class PlantNode(LockstepNode):
    """Clock master: step k -> k+1 only after the command stamped t_k."""

    def __init__(self, **kw) -> None:
        super().__init__("plant_node", **kw)
        self.dt = self.dt_ns * 1e-9
        q = LOCKSTEP_QOS
        self.pub_clock = self.create_publisher(Clock, "/clock", q)
        self._setup_system()
        self.free_factor = self.scenario["plant.real_time_factor"]
        self._free_timer = None                 # paced mode's stepping timer, made at the start
        if self.free_factor > 0:
            self._latest_u = self._initial_command()        # until a command arrives
            self._command_sub = self.create_subscription(self.command_type, self.command_topic, self._take_latest,
                                                         LATEST_QOS, raw=True)
        else:
            self._command_sub = self.create_subscription(self.command_type, self.command_topic, self._on_command, q,
                                                         raw=True)
        self.k = 0
        self.started = False
        # the start handshake (smrac_ros.ros.lockstep): the tokens of the peers that said they are matched
        self.ready = {"reference": set(), "controller": set(), "recorder": set()}
        self.create_subscription(String, READY_TOPIC, self._on_ready, READY_QOS)
        # Flow control: stay at most RECORDER_WINDOW steps ahead of the slowest recorder, so a
        # recorder that lags never loses a message off the publishers' depth-100 history.
        self.recorded_through = -1
        self.create_subscription(UInt64, "/smrac/recorder_progress", self._on_recorder_progress, q)
        self._held = False
        # publishers and the peers they need before step 0 (plus the recorders)
        self._needs = {"clock": (self.pub_clock, 1), "state": (self.pub_state, 1)}
        self.progress("controller_node and reference_node (discovery)", startup=True)
        self._start_timer = self.create_timer(0.02, self._try_start, clock=self._wall)

    # -- what is the aircraft's (the hooks a plant node of another system overrides) --------------
    command_topic = "/controller/surfaces"
    command_type = Vector3Stamped

    def _setup_system(self) -> None:
        """The aircraft's objects and topics (``pub_state`` is the controller's input)."""
        self.objects = build(self.scenario)
        self.plant = self.objects.plant
        q = LOCKSTEP_QOS
        self.pub_att = self.create_publisher(Vector3Stamped, "/aircraft/attitude", q)
        self.pub_rates = self.create_publisher(Vector3Stamped, "/aircraft/body_rates", q)
        self.pub_air = self.create_publisher(Vector3Stamped, "/aircraft/air_data", q)
        self.pub_state = self.create_publisher(Float64MultiArray, "/aircraft/state", q)
        self.pub_truth = self.create_publisher(Float64MultiArray, "/aircraft/truth", q)
        self.sensors = self.objects.sensors
        # serialized bytes both ways (smrac_ros.ros.cdr): the message objects cost more than DDS
        self._wire = [WIRE[t] for t in ("/aircraft/attitude", "/aircraft/body_rates", "/aircraft/air_data",
                                        "/aircraft/state", "/aircraft/truth")]

    def _initial_command(self) -> list:
        """Paced mode's command before the first arrives: the trim."""
        return self.objects.maneuver.sample(0.0).u_r.tolist()

    def _decode_command(self, data: bytes):
        """(t_ns, u) of a command message (``CdrError`` when malformed)."""
        t_ns, _frame, u = decode_vector3_stamped(data)
        return t_ns, u

    def _stepped(self, x) -> None:
        """What the plant's step returned (the aircraft's plant keeps its own state)."""

    def _last_command(self, u) -> None:
        """The command stamped at the end of the run: the actuators take it (no step follows)."""
        self.plant.actuate(u, self.dt)

    def diagnostic_report(self) -> diagnostics.Report:
        return diagnostics.plant_report(self.plant, self.k * self.dt_ns * 1e-9, self.k, self._held)

    def _on_ready(self, msg) -> None:
        said = parse_ready(msg.data)
        if said is not None and said[0] in self.ready:
            self.ready[said[0]].add(said[1])

    @property
    def recorders_ready(self) -> int:
        """How many recorders said every writer is matched to them."""
        return len(self.ready["recorder"])

    def _peers_not_ready(self) -> list:
        """The lockstep peers that have not yet said their inputs are matched (timer-mode ones never do)."""
        lockstep = [role for role, key in (("reference", "reference.mode"), ("controller", "controller.mode"))
                    if self.scenario[key] == "lockstep"]
        return [f"{role}_node ({READY_TOPIC})" for role in lockstep if not self.ready[role]]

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
        if self.count_publishers(self.command_topic) < 1:
            missing.append(f"controller_node ({self.command_topic})")
        if self.count_publishers("/reference/state") < 1:
            missing.append("reference_node (/reference/state)")
        if not self.publishers_matched(self._needs):
            missing.append("subscribers of /clock and /aircraft/state")
        if self._command_sub.get_publisher_count() < 1:
            missing.append(f"{self.command_topic} matched to this node")
        missing += self._peers_not_ready()
        if self.recorders_ready < recorders:
            missing.append(f"{recorders} recorder(s) on {READY_TOPIC} (ros.expected_recorders)")
        if missing:
            self._waiting_for = ", ".join(missing)     # named by the startup watchdog if it fires
            return
        self.started = True
        self._start_timer.cancel()
        if self.free_factor > 0:
            self._free_timer = self.create_timer(self.dt / self.free_factor, self._free_step, clock=self._wall)
            return
        self._publish_step()

    # -- free running (plant.real_time_factor > 0) ---------------------------------------------
    def _take_latest(self, data: bytes) -> None:
        try:
            _t, u = self._decode_command(data)
        except CdrError as exc:
            self.get_logger().error(f"{self.command_topic}: refused: {exc}", throttle_duration_sec=1.0)
            return
        if all(map(math.isfinite, u)):
            self._latest_u = list(u)

    def _free_step(self) -> None:
        """One paced step: publish step k, then integrate to t_k+1 with the latest command."""
        self._publish_step()
        if self.k >= self.steps:
            self._last_command(self._latest_u)
            self._free_timer.cancel()
            self.finished = True
            return
        if self._step_plant(self._latest_u, self.k):
            self.k += 1

    def _step_plant(self, u, k: int) -> bool:
        """Integrate period k; a plant that cannot go on (``PlantFailure``) fails the node, naming why."""
        try:
            self._stepped(self.plant.step(u, self.dt))
            return True
        except PlantFailure as exc:
            if self._free_timer is not None:
                self._free_timer.cancel()
            self.fail(exc.during_step(k * self.dt_ns * 1e-9))
            return False

    def _publish_step(self) -> None:
        """Step k: /clock(t_k), then the aircraft topics."""
        self._publish_clock()
        self._publish_state()

    def _publish_clock(self) -> None:
        t_ns = self.k * self.dt_ns
        self.pub_clock.publish(encode_clock(t_ns))
        self.set_sim_time(t_ns)

    def _publish_state(self) -> None:
        t_ns = self.k * self.dt_ns
        truth = self.plant.x.tolist() + self.plant.surfaces.tolist()
        x_seen, surfaces_seen = self.sensors.measure(self.plant.x, self.plant.surfaces)
        x = x_seen.tolist()
        att, rates, air, state, truth_codec = self._wire
        # the controller's input first, then the topics only the recorder and other users read
        self.pub_state.publish(state.encode(t_ns, x + surfaces_seen.tolist()))
        self.pub_truth.publish(truth_codec.encode(t_ns, truth))
        self.pub_att.publish(att.encode(t_ns, x[0], x[1], x[2]))
        self.pub_rates.publish(rates.encode(t_ns, x[3], x[4], x[5]))
        self.pub_air.publish(air.encode(t_ns, x[6], x[7], self.plant.airspeed))
        self.progress(f"controller_node on {self.command_topic}")

    def _on_command(self, data: bytes) -> None:
        if not self.started or self.finished:
            return
        topic = self.command_topic
        try:
            t_ns, u = self._decode_command(data)
        except CdrError as exc:
            self.get_logger().error(f"{topic}: refused: {exc}")
            return
        expected = self.k * self.dt_ns
        if t_ns != expected:
            self.get_logger().error(f"{topic}: stamp {t_ns} ns refused (expected {expected} ns)")
            return
        if not all(map(math.isfinite, u)):
            self.get_logger().error(f"{topic}: non-finite command {list(u)} refused")
            return
        if self.k >= self.steps:
            self._last_command(u)
            self.finished = True
            return
        self.k += 1
        held = self._recorders_behind()
        if not held:
            # Sim time advances to t_k+1 first: /clock needs no state, so the reference node
            # computes its sample for t_k+1 while this node actuates and integrates
            self._publish_clock()
        if not self._step_plant(u, self.k - 1):      # actuator limits, then RK4 over the period
            return
        if held:
            self._held = True
            self.progress("the recorder on /smrac/recorder_progress")
            return
        self._publish_state()


def main(args=None) -> int:
    from smrac_ros.nodes.system_nodes import SystemPlantNode, for_system
    return run_node(for_system(PlantNode, SystemPlantNode, "plant_node"), "plant_node", args)


if __name__ == "__main__":
    sys.exit(main())
