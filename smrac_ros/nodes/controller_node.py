"""controller_node: the SMRAC law on the exact-stamp join of /aircraft/state and /reference/state."""

from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray

from smrac_ros.aircraft.maneuver import ReferenceSample
from smrac_ros.ros.conversions import (DIAGNOSTICS_LAYOUT, ESTIMATES_LAYOUT, REFERENCE_LAYOUT, STATE_LAYOUT,
                                       LayoutError, array_from_labelled, labelled_array, vector3_stamped)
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
        self.create_subscription(Float64MultiArray, "/aircraft/state", self._on_state, q)
        self.create_subscription(Float64MultiArray, "/reference/state", self._on_reference, q)
        self.k = 0
        self.state = None
        self.reference = None
        self.progress("plant_node on /aircraft/state", startup=True)

    def _accept(self, topic, msg, layout):
        try:
            t_ns, values = array_from_labelled(msg, layout)
        except LayoutError as exc:
            self.get_logger().error(f"{topic}: refused: {exc}")
            return None
        expected = self.k * self.dt_ns
        if t_ns != expected:
            kind = "stale or duplicate" if t_ns < expected else "from the future"
            self.get_logger().error(f"{topic}: refused {kind} stamp {t_ns} ns (expected {expected} ns)")
            return None
        return values

    def _on_state(self, msg) -> None:
        v = self._accept("/aircraft/state", msg, STATE_LAYOUT)
        if v is not None:
            self.state = v[:8]
            self._maybe_act()

    def _on_reference(self, msg) -> None:
        v = self._accept("/reference/state", msg, REFERENCE_LAYOUT)
        if v is not None:
            self.reference = v
            self._maybe_act()

    def _maybe_act(self) -> None:
        if self.state is None or self.reference is None or self.finished:
            self.progress("reference_node on /reference/state" if self.reference is None
                          else "plant_node on /aircraft/state")
            return
        t_ns = self.k * self.dt_ns
        ref = ReferenceSample.from_vector(t_ns * 1e-9, self.reference)
        u = self.controller.command(self.state, ref)
        smrac = self.controller.smrac
        self.pub_surfaces.publish(vector3_stamped(t_ns, "surfaces", u))
        self.pub_estimates.publish(labelled_array(ESTIMATES_LAYOUT, t_ns,
                                                  np.concatenate([smrac.A_hat.ravel(), smrac.B_hat.ravel()])))
        self.controller.step_estimates(self.dt, u)
        self.pub_diag.publish(labelled_array(DIAGNOSTICS_LAYOUT, t_ns, self.controller.diagnostics()))
        self.state = self.reference = None
        self.k += 1
        if self.k > self.steps:
            self.finished = True
        self.progress("plant_node on /aircraft/state")


def main(args=None) -> int:
    return run_node(ControllerNode, "controller_node", args)


if __name__ == "__main__":
    sys.exit(main())
