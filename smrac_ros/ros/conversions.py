"""Pure message <-> array conversions (testable without spinning).

Float64MultiArray layouts used on our topics: ``layout.dim[0].label`` holds the comma-separated
element labels and ``dim[0].size`` their count; ``data[0]`` is always the sim time of the step in
integer nanoseconds (exact as a float64 below 2^53 ns, about 104 days), so that every array can be
joined by exact stamp like a header.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from smrac_ros.aircraft.controller import DIAGNOSTIC_LABELS
from smrac_ros.aircraft.model import REGRESSOR_LABELS, STATE_LABELS, SURFACE_LABELS

STATE_LAYOUT = ("t_ns",) + STATE_LABELS + tuple(f"surface_{s}" for s in SURFACE_LABELS)
REFERENCE_LAYOUT = ("t_ns", "phi_r", "theta_r", "psi_r", "p_r", "q_r", "r_r", "p_r_dot", "q_r_dot", "r_r_dot",
                    "u_r_aileron", "u_r_rudder", "u_r_elevator", "alpha_r", "beta_r")
ESTIMATES_LAYOUT = (("t_ns",) + tuple(f"A_hat[{r}][{c}]" for r in "pqr" for c in REGRESSOR_LABELS)
                    + tuple(f"B_hat[{r}][{c}]" for r in "pqr" for c in SURFACE_LABELS))
DIAGNOSTICS_LAYOUT = ("t_ns",) + DIAGNOSTIC_LABELS


class LayoutError(ValueError):
    """A Float64MultiArray that does not match the documented layout."""


def time_msg(t_ns: int) -> Time:
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def vector3_stamped(t_ns: int, frame_id: str, xyz) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in xyz)
    return msg


def vector3_to_array(msg: Vector3Stamped) -> np.ndarray:
    return np.array([msg.vector.x, msg.vector.y, msg.vector.z])


def labelled_array(layout: Sequence[str], t_ns: int, values) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(layout), size=len(layout), stride=len(layout))]
    msg.data = [float(t_ns)] + [float(v) for v in values]
    return msg


def array_from_labelled(msg: Float64MultiArray, layout: Sequence[str]):
    """Return ``(t_ns, values)``; raises ``LayoutError`` with the reason on a malformed message."""
    data = np.asarray(msg.data, dtype=float)
    if data.size != len(layout):
        raise LayoutError(f"expected {len(layout)} elements ({layout[1]}..), got {data.size}")
    if not np.all(np.isfinite(data)):
        bad = [layout[i] for i in np.flatnonzero(~np.isfinite(data))]
        raise LayoutError(f"non-finite values in {bad}")
    t = data[0]
    if t < 0 or t != np.floor(t):
        raise LayoutError(f"t_ns must be a non-negative integer, got {t}")
    return int(t), data[1:]
