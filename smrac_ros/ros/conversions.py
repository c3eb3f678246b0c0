"""Pure message <-> array conversions (testable without spinning), and the wire codec of each topic.

Float64MultiArray layouts used on our topics: ``layout.dim[0].label`` holds the comma-separated
element labels and ``dim[0].size`` their count; ``data[0]`` is always the sim time of the step in
integer nanoseconds (exact as a float64 below 2^53 ns, about 104 days), so that every array can be
joined by exact stamp like a header.

The nodes publish and take serialized bytes (``WIRE``, see smrac_ros.ros.cdr); the message-object
helpers below are for code that talks to us through ordinary rclpy messages (tests, tools).
"""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from smrac_ros.aircraft.controller import DIAGNOSTIC_LABELS
from smrac_ros.aircraft.model import REGRESSOR_LABELS, STATE_LABELS, SURFACE_LABELS
from smrac_ros.ros.cdr import CdrError, LabelledArrayCodec, Vector3StampedCodec

STATE_LAYOUT = ("t_ns",) + STATE_LABELS + tuple(f"surface_{s}" for s in SURFACE_LABELS)
REFERENCE_LAYOUT = ("t_ns", "phi_r", "theta_r", "psi_r", "p_r", "q_r", "r_r", "p_r_dot", "q_r_dot", "r_r_dot",
                    "u_r_aileron", "u_r_rudder", "u_r_elevator", "alpha_r", "beta_r")


def estimates_layout(regressor_labels=REGRESSOR_LABELS) -> tuple:
    """Labels of /controller/estimates: t_ns, A_hat row by row over the regressor's columns, B_hat."""
    return (("t_ns",) + tuple(f"A_hat[{r}][{c}]" for r in "pqr" for c in regressor_labels)
            + tuple(f"B_hat[{r}][{c}]" for r in "pqr" for c in SURFACE_LABELS))


ESTIMATES_LAYOUT = estimates_layout()     # the paper's regressor (controller.pitch_terms: none)
DIAGNOSTICS_LAYOUT = ("t_ns",) + DIAGNOSTIC_LABELS


LayoutError = CdrError       # a received array that does not match its documented layout

# The codec of every Vector3Stamped / Float64MultiArray topic: frame_id or layout, fixed per topic.
WIRE = {
    "/aircraft/attitude": Vector3StampedCodec("world_euler"),
    "/aircraft/body_rates": Vector3StampedCodec("body_stability"),
    "/aircraft/air_data": Vector3StampedCodec("air_data"),
    "/aircraft/state": LabelledArrayCodec(STATE_LAYOUT),         # what the sensors measure
    "/aircraft/truth": LabelledArrayCodec(STATE_LAYOUT),         # the true state, for records and metrics
    "/reference/attitude": Vector3StampedCodec("world_euler"),
    "/reference/body_rates": Vector3StampedCodec("body_stability"),
    "/reference/body_accel": Vector3StampedCodec("body_stability"),
    "/reference/state": LabelledArrayCodec(REFERENCE_LAYOUT),
    "/controller/surfaces": Vector3StampedCodec("surfaces"),
    "/controller/estimates": LabelledArrayCodec(ESTIMATES_LAYOUT),
    "/controller/diagnostics": LabelledArrayCodec(DIAGNOSTICS_LAYOUT),
}


def time_msg(t_ns: int) -> Time:
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def vector3_stamped(t_ns: int, frame_id: str, xyz) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in xyz)
    return msg


def labelled_array(layout: Sequence[str], t_ns: int, values) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(layout), size=len(layout), stride=len(layout))]
    msg.data = [float(t_ns)] + [float(v) for v in values]
    return msg
