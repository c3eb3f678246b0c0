"""reference_node: publishes the reference sample of the scenario's system for every /clock tick.

/reference/state carries the sample's vector (``as_vector()``: sigma_r, omega_r, omega_r_dot and
what the system adds, ``smrac_ros.ros.system_topics``), and /reference/{attitude, body_rates,
body_accel} its first three for a system of three degrees of freedom. With ``reference.mode: timer``
it publishes instead on a timer at ``scenario.control_rate_hz`` on its ROS clock (sim time from
/clock with ``use_sim_time``, else wall time), sampled at the clock's time.
"""

from __future__ import annotations

import sys

import numpy as np

from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from smrac_ros.ros.cdr import CdrError, decode_stamp
from smrac_ros.ros.lockstep import LOCKSTEP_QOS, LockstepNode, run_node
from smrac_ros.ros.system_topics import SystemTopics
from smrac_ros.systems import system_of


PLAN_STEPS = 6000          # samples planned before the run (60 s at 100 Hz, 0.7 MB)


class ReferenceNode(LockstepNode):
    """sigma_r, omega_r, omega_r_dot and the full sample at each sim time t_k."""

    MODE_KEY = "reference.mode"

    def __init__(self, **kw) -> None:
        super().__init__("reference_node", **kw)
        q = LOCKSTEP_QOS
        self._setup_system()
        if self.timer_mode:
            self._sim_time = self.get_parameter("use_sim_time").value
            self._t0_ns = None               # wall time: the reference starts at the first tick
            self.create_timer(self.dt_ns * 1e-9, self._tick)              # the node's ROS clock
            return
        # serialized bytes both ways (smrac_ros.ros.cdr): the message objects cost more than DDS
        self.announce_ready("reference", [self.create_subscription(Clock, "/clock", self._on_clock, q, raw=True)])
        self.next_k = 0
        # Plan the first PLAN_STEPS samples now (during discovery), stream the rest: the same
        # sequential generator either way, so the values are identical and memory stays bounded.
        n_plan = min(self.steps, PLAN_STEPS) + 1
        self._plan = np.array([self.generator.sample(k * self.dt_ns * 1e-9).as_vector() for k in range(n_plan)])
        self._next = None
        self.progress("plant_node on /clock", startup=True)

    def _setup_system(self) -> None:
        """The system's reference (``self.generator``: ``sample(t).as_vector()``) and its topics."""
        system = system_of(self.scenario)
        objects = system.build(self.scenario)
        self.generator = objects.reference
        t = SystemTopics.of_run(system, objects)
        self.single_publisher_topics = t.single_publisher_topics()
        codecs = t.codecs()
        q = LOCKSTEP_QOS
        self.pub_state = self.create_publisher(Float64MultiArray, "/reference/state", q)
        self._state_codec = codecs["/reference/state"]
        # serialized bytes (smrac_ros.ros.cdr): the message objects cost more than DDS
        self._vectors = [(self.create_publisher(Vector3Stamped, name, q), codecs[name]) for name, _ in t.reference_vectors]

    def _on_clock(self, data: bytes) -> None:
        try:
            t_ns = decode_stamp(data)
        except CdrError as exc:
            self.get_logger().error(f"/clock: refused: {exc}")
            return
        if t_ns != self.next_k * self.dt_ns:
            self.get_logger().error(f"/clock: {t_ns} ns refused (expected {self.next_k * self.dt_ns} ns)")
            return
        self.set_sim_time(t_ns)
        k = self.next_k
        if k < len(self._plan):
            v = self._plan[k]
        elif self._next is not None and self._next[0] == k:
            v = self._next[1]
        else:
            v = self.generator.sample(t_ns * 1e-9).as_vector()
        self._publish(t_ns, v.tolist())
        self.next_k += 1
        self.steps_done = self.next_k
        if self.next_k > self.steps:
            self.finished = True
        elif self.next_k >= len(self._plan):
            # past the plan: sample the next step now, while the controller and the plant work
            self._next = (self.next_k, self.generator.sample(self.next_k * self.dt_ns * 1e-9).as_vector())
        self.progress("plant_node on /clock")

    def _tick(self) -> None:
        """Timer mode: the sample at the clock's time (sim time; or wall time since the first tick).

        With sim time the node's part ends at scenario.duration, as in lockstep.
        """
        t_ns = self.get_clock().now().nanoseconds
        if self._t0_ns is None:
            self._t0_ns = 0 if self._sim_time else t_ns
        t_run = t_ns - self._t0_ns
        self._publish(t_ns, self.generator.sample(t_run * 1e-9).as_vector().tolist())
        self.steps_done += 1
        self.progress("the clock")
        if self._sim_time and t_run >= self.steps * self.dt_ns:
            self.finished = True

    def _publish(self, t_ns: int, v) -> None:
        self.pub_state.publish(self._state_codec.encode(t_ns, v))            # the controller's input first
        for j, (pub, codec) in enumerate(self._vectors):                    # sigma_r, omega_r, omega_r_dot
            pub.publish(codec.encode(t_ns, *v[3 * j:3 * j + 3]))


def main(args=None) -> int:
    return run_node(ReferenceNode, "reference_node", args)


if __name__ == "__main__":
    sys.exit(main())
