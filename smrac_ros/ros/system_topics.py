"""The topics of any system's run (``smrac_ros.systems``): names, message types and layouts.

For a system named N whose input is called I (``System.input_name``)::

  /clock                   rosgraph_msgs/Clock          the plant's sim time
  /N/state                 Float64MultiArray  t_ns, sigma, omega, eta, <prefix><input>: what the law is
                                              given (the sensors' measurement; labelled)
  /N/truth                 Float64MultiArray  the same layout: the true state, for records and metrics
  /N/attitude              Vector3Stamped     sigma, as measured  (frame_id System.frame("sigma"))
  /N/body_rates            Vector3Stamped     omega, as measured  (frame_id System.frame("omega"))
  /N/<topic>               Vector3Stamped     the system's own (System.state_vectors)
  /reference/state         Float64MultiArray  t_ns, <sigma>_r, <omega>_r, <omega>_r_dot (and the system's
                                              ``reference_extra``)
  /reference/attitude, /reference/body_rates, /reference/body_accel   Vector3Stamped
  /controller/I            Vector3Stamped     the command u      (frame_id System.frame("input"))
  /controller/estimates    Float64MultiArray  t_ns, A_hat row by row, B_hat row by row
  /controller/diagnostics  Float64MultiArray  t_ns, the law's own signals (its ``diagnostic_labels``)

``<prefix><input>`` (``System.applied_prefix``: ``applied_`` unless the system names its own) in the state
stamped t_k is where the actuators are at t_k: what they gave over [t_k-1, t_k) (zeros at t_0). The
law's estimates step with it and u_k, as in the in-process loop. The ``Vector3Stamped`` topics of
sigma, omega and the input exist when they have three elements (the Float64MultiArray topics always
do). A_hat's columns are the regressor's (``RunObjects.regressor_labels``), numbered without names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

from smrac_ros.ros.cdr import LabelledArrayCodec, Vector3StampedCodec
from smrac_ros.systems import System

ARRAY = "std_msgs/msg/Float64MultiArray"
VECTOR = "geometry_msgs/msg/Vector3Stamped"
# /controller/diagnostics of a law without its own signals (a baseline that learns nothing)
BASELINE_DIAGNOSTICS = ("error", "saturated_axes", "B_hat_sigma_min")


@dataclass(frozen=True)
class SystemTopics:
    """Names, types and codecs of one system's topics (see the module docstring).

    Parameters
    ----------
    system : System
    p : int
        The regressor's length (A_hat's columns), known once the model is built (only the
        estimates' layout needs it).
    columns : tuple of str
        The regressor's labels (``RunObjects.regressor_labels``; numbered when empty).
    diagnostic_labels : tuple of str
        The law's diagnostics (its ``diagnostic_labels``; ``BASELINE_DIAGNOSTICS`` when empty).
    """

    system: System
    p: int = 0
    columns: Tuple[str, ...] = ()
    diagnostic_labels: Tuple[str, ...] = ()

    @classmethod
    def of_run(cls, system: System, objects) -> "SystemTopics":
        """The topics of a run of ``system`` made of ``objects`` (``System.build``'s)."""
        c = objects.controller
        labels = tuple(getattr(c, "diagnostic_labels", ()) or (system.diagnostic_labels() if hasattr(c, "diagnostics")
                                                              else ()))
        return cls(system, c.estimates.A_hat.shape[1], tuple(objects.regressor_labels), labels)

    @property
    def prefix(self) -> str:
        return f"/{self.system.name}"

    @property
    def state(self) -> str:
        return f"{self.prefix}/state"

    @property
    def truth(self) -> str:
        return f"{self.prefix}/truth"

    @property
    def command(self) -> str:
        return f"/controller/{self.system.input_name}"

    @property
    def vectors(self) -> bool:
        """True when sigma, omega and the input each have three elements (Vector3Stamped topics)."""
        return self.system.n == 3 and len(self.system.input_labels) == 3

    @property
    def state_vectors(self) -> Tuple[Tuple[str, str], ...]:
        """(topic, frame_id) of the plant's Vector3Stamped topics, in publishing order."""
        s = self.system
        out = ((f"{self.prefix}/attitude", s.frame("sigma")), (f"{self.prefix}/body_rates", s.frame("omega"))
               ) if self.vectors else ()
        return out + tuple((f"{self.prefix}/{name}", frame) for name, frame in s.state_vectors)

    @property
    def reference_vectors(self) -> Tuple[Tuple[str, str], ...]:
        s = self.system
        return ((("/reference/attitude", s.frame("sigma")), ("/reference/body_rates", s.frame("omega")),
                 ("/reference/body_accel", s.frame("omega_dot"))) if self.vectors else ())

    def state_layout(self) -> Tuple[str, ...]:
        s = self.system
        return (("t_ns",) + s.sigma_labels + s.omega_labels + s.eta_labels
                + tuple(f"{s.applied_prefix}{u}" for u in s.input_labels))

    def reference_layout(self) -> Tuple[str, ...]:
        s = self.system
        return (("t_ns",) + tuple(f"{x}_r" for x in s.sigma_labels) + tuple(f"{w}_r" for w in s.omega_labels)
                + tuple(f"{w}_r_dot" for w in s.omega_labels) + s.reference_extra)

    def estimates_layout(self) -> Tuple[str, ...]:
        s = self.system
        cols = self.columns or tuple(str(j) for j in range(self.p))
        return (("t_ns",) + tuple(f"A_hat[{w}][{j}]" for w in s.omega_labels for j in cols)
                + tuple(f"B_hat[{w}][{u}]" for w in s.omega_labels for u in s.input_labels))

    def diagnostics_layout(self) -> Tuple[str, ...]:
        return ("t_ns",) + (self.diagnostic_labels or BASELINE_DIAGNOSTICS)

    def table(self) -> Dict[str, str]:
        """{topic: ROS type name} of every topic of the run (what the recorder records)."""
        t = {"/clock": "rosgraph_msgs/msg/Clock"}
        t.update({name: VECTOR for name, _ in self.state_vectors})
        t.update({self.state: ARRAY, self.truth: ARRAY})
        t.update({name: VECTOR for name, _ in self.reference_vectors})
        t.update({"/reference/state": ARRAY, self.command: VECTOR if self.vectors else ARRAY,
                  "/controller/estimates": ARRAY, "/controller/diagnostics": ARRAY})
        return t

    def codecs(self) -> Dict[str, object]:
        """{topic: codec} (``smrac_ros.ros.cdr``) of every topic but /clock."""
        c = {self.state: LabelledArrayCodec(self.state_layout()), self.truth: LabelledArrayCodec(self.state_layout()),
             "/reference/state": LabelledArrayCodec(self.reference_layout()),
             "/controller/estimates": LabelledArrayCodec(self.estimates_layout()),
             "/controller/diagnostics": LabelledArrayCodec(self.diagnostics_layout()),
             self.command: (Vector3StampedCodec(self.system.frame("input")) if self.vectors
                            else LabelledArrayCodec(("t_ns",) + self.system.input_labels))}
        c.update({name: Vector3StampedCodec(frame) for name, frame in self.state_vectors + self.reference_vectors})
        return c

    def single_publisher_topics(self) -> Tuple[str, ...]:
        """Every topic of a run has exactly one publisher (``smrac_ros.ros.domain.ForeignPublishers``)."""
        from smrac_ros.ros.lockstep import HANDSHAKE_TOPICS
        return tuple(self.table()) + HANDSHAKE_TOPICS
