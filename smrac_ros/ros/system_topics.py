"""The topics of any system's run (``smrac_ros.systems``): names, message types and layouts.

For a system named N whose input is called I (``System.input_name``)::

  /clock                   rosgraph_msgs/Clock          the plant's sim time
  /N/state                 Float64MultiArray  t_ns, sigma, omega, eta, applied_<input>  (labelled)
  /N/attitude              Vector3Stamped     sigma              (frame_id "N_sigma")
  /N/body_rates            Vector3Stamped     omega              (frame_id "N_omega")
  /reference/state         Float64MultiArray  t_ns, <sigma>_r, <omega>_r, <omega>_r_dot (and the system's
                                              ``reference_extra``)
  /reference/attitude, /reference/body_rates, /reference/body_accel   Vector3Stamped
  /controller/I            Vector3Stamped     the command u      (frame_id I)
  /controller/estimates    Float64MultiArray  t_ns, A_hat row by row, B_hat row by row
  /controller/diagnostics  Float64MultiArray  t_ns, error, saturated_axes, B_hat_sigma_min

``applied_*`` in the state stamped t_k is where the actuators are at t_k: what they gave over
[t_k-1, t_k) (zeros at t_0). The law's estimates step with it and u_k, as in the in-process loop. The
``Vector3Stamped`` topics exist when sigma, omega and the input have three elements (the
Float64MultiArray topics always do). A_hat's columns are the regressor's, numbered.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

from smrac_ros.ros.cdr import LabelledArrayCodec, Vector3StampedCodec
from smrac_ros.systems import System

ARRAY = "std_msgs/msg/Float64MultiArray"
VECTOR = "geometry_msgs/msg/Vector3Stamped"
DIAGNOSTIC_LABELS = ("error", "saturated_axes", "B_hat_sigma_min")


@dataclass(frozen=True)
class SystemTopics:
    """Names, types and codecs of one system's topics (see the module docstring).

    Parameters
    ----------
    system : System
    p : int
        The regressor's length (A_hat's columns), known once the model is built (only the
        estimates' layout needs it).
    """

    system: System
    p: int = 0

    @property
    def prefix(self) -> str:
        return f"/{self.system.name}"

    @property
    def state(self) -> str:
        return f"{self.prefix}/state"

    @property
    def command(self) -> str:
        return f"/controller/{self.system.input_name}"

    @property
    def vectors(self) -> bool:
        """True when sigma, omega and the input each have three elements (Vector3Stamped topics)."""
        return self.system.n == 3 and len(self.system.input_labels) == 3

    def state_layout(self) -> Tuple[str, ...]:
        s = self.system
        return ("t_ns",) + s.sigma_labels + s.omega_labels + s.eta_labels + tuple(f"applied_{u}" for u in s.input_labels)

    def reference_layout(self) -> Tuple[str, ...]:
        s = self.system
        return (("t_ns",) + tuple(f"{x}_r" for x in s.sigma_labels) + tuple(f"{w}_r" for w in s.omega_labels)
                + tuple(f"{w}_r_dot" for w in s.omega_labels) + s.reference_extra)

    def estimates_layout(self) -> Tuple[str, ...]:
        s = self.system
        return (("t_ns",) + tuple(f"A_hat[{w}][{j}]" for w in s.omega_labels for j in range(self.p))
                + tuple(f"B_hat[{w}][{u}]" for w in s.omega_labels for u in s.input_labels))

    def table(self) -> Dict[str, str]:
        """{topic: ROS type name} of every topic of the run (what the recorder records)."""
        t = {"/clock": "rosgraph_msgs/msg/Clock", self.state: ARRAY, "/reference/state": ARRAY,
             "/controller/estimates": ARRAY, "/controller/diagnostics": ARRAY,
             self.command: VECTOR if self.vectors else ARRAY}
        if self.vectors:
            t.update({f"{self.prefix}/attitude": VECTOR, f"{self.prefix}/body_rates": VECTOR,
                      "/reference/attitude": VECTOR, "/reference/body_rates": VECTOR, "/reference/body_accel": VECTOR})
        return t

    def codecs(self) -> Dict[str, object]:
        """{topic: codec} (``smrac_ros.ros.cdr``) of every topic but /clock."""
        name = self.system.name
        c = {self.state: LabelledArrayCodec(self.state_layout()),
             "/reference/state": LabelledArrayCodec(self.reference_layout()),
             "/controller/estimates": LabelledArrayCodec(self.estimates_layout()),
             "/controller/diagnostics": LabelledArrayCodec(("t_ns",) + DIAGNOSTIC_LABELS),
             self.command: (Vector3StampedCodec(self.system.input_name) if self.vectors
                            else LabelledArrayCodec(("t_ns",) + self.system.input_labels))}
        if self.vectors:
            c.update({f"{self.prefix}/attitude": Vector3StampedCodec(f"{name}_sigma"),
                      f"{self.prefix}/body_rates": Vector3StampedCodec(f"{name}_omega"),
                      "/reference/attitude": Vector3StampedCodec(f"{name}_sigma"),
                      "/reference/body_rates": Vector3StampedCodec(f"{name}_omega"),
                      "/reference/body_accel": Vector3StampedCodec(f"{name}_omega_dot")})
        return c

    def single_publisher_topics(self) -> Tuple[str, ...]:
        """Every topic of a run has exactly one publisher (``smrac_ros.ros.domain.ForeignPublishers``)."""
        from smrac_ros.ros.lockstep import HANDSHAKE_TOPICS
        return tuple(self.table()) + HANDSHAKE_TOPICS

    @property
    def closing_topics(self) -> Tuple[str, str]:
        """The topics whose last message closes a lockstep recording."""
        return ("/controller/diagnostics", self.state)
