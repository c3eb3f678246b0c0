"""controller_node: the SMRAC law on the exact-stamp join of /aircraft/state and /reference/state."""

from __future__ import annotations

import sys

from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray

from smrac_ros.aircraft.maneuver import ReferenceSample
from smrac_ros.ros.conversions import WIRE, LayoutError
from smrac_ros.ros.lockstep import LOCKSTEP_QOS, LockstepNode, run_node
from smrac_ros.sim.build import controller, nominal_params


class ControllerNode(LockstepNode):
    """Acts on step k only when the state and the reference stamped t_k have both arrived."""

    def __init__(self, **kw) -> None:
        super().__init__("controller_node", **kw)
        self.controller = controller(self.scenario, nominal_params(self.scenario))
        self.dt = self.dt_ns * 1e-9
        q = LOCKSTEP_QOS
        self.pub_surfaces = self.create_publisher(Vector3Stamped, "/controller/surfaces", q)
        self.pub_estimates = self.create_publisher(Float64MultiArray, "/controller/estimates", q)
        self.pub_diag = self.create_publisher(Float64MultiArray, "/controller/diagnostics", q)
        # serialized bytes both ways (smrac_ros.ros.cdr): the message objects cost more than DDS
        self.create_subscription(Float64MultiArray, "/aircraft/state", self._on_state, q, raw=True)
        self.create_subscription(Float64MultiArray, "/reference/state", self._on_reference, q, raw=True)
        self._surfaces, self._estimates, self._diagnostics = (
            WIRE["/controller/surfaces"], WIRE["/controller/estimates"], WIRE["/controller/diagnostics"])
        self.k = 0
        self.state = None
        self.reference = None
        self.progress("plant_node on /aircraft/state", startup=True)

    def _accept(self, topic, data: bytes):
        try:
            t_ns, values = WIRE[topic].decode(data)
        except LayoutError as exc:
            self.get_logger().error(f"{topic}: refused: {exc}")
            return None
        expected = self.k * self.dt_ns
        if t_ns != expected:
            kind = "stale or duplicate" if t_ns < expected else "from the future"
            self.get_logger().error(f"{topic}: refused {kind} stamp {t_ns} ns (expected {expected} ns)")
            return None
        return values

    def _on_state(self, data: bytes) -> None:
        v = self._accept("/aircraft/state", data)
        if v is not None:
            self.state = v[:8]
            self.surfaces = v[8:11]                # measured positions at t_k (the hedged law uses them)
            self._maybe_act()

    def _on_reference(self, data: bytes) -> None:
        v = self._accept("/reference/state", data)
        if v is not None:
            self.reference = v
            self._maybe_act()

    def _maybe_act(self) -> None:
        if self.state is None or self.reference is None or self.finished:
            self.progress("reference_node on /reference/state" if self.reference is None
                          else "plant_node on /aircraft/state")
            return
        t_ns = self.k * self.dt_ns
        self.set_sim_time(t_ns)
        ref = ReferenceSample.from_vector(t_ns * 1e-9, self.reference)
        u = self.controller.command(self.state, ref)
        smrac = self.controller.smrac
        self.pub_surfaces.publish(self._surfaces.encode(t_ns, *u.tolist()))
        self.pub_estimates.publish(self._estimates.encode(t_ns, smrac.A_hat.ravel().tolist() + smrac.B_hat.ravel().tolist()))
        self.controller.step_estimates(self.dt, u, self.surfaces)
        self.pub_diag.publish(self._diagnostics.encode(t_ns, self.controller.diagnostics().tolist()))
        self.state = self.reference = None
        self.k += 1
        if self.k > self.steps:
            self.finished = True
        self.progress("plant_node on /aircraft/state")


def main(args=None) -> int:
    return run_node(ControllerNode, "controller_node", args)


if __name__ == "__main__":
    sys.exit(main())
