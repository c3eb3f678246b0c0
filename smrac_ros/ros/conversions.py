"""Pure message <-> array conversions (testable without spinning).

Float64MultiArray layouts used on our topics: ``layout.dim[0].label`` holds the comma-separated
element labels and ``dim[0].size`` their count; ``data[0]`` is always the sim time of the step in
integer nanoseconds (exact as a float64 below 2^53 ns, about 104 days), so that every array can be
joined by exact stamp like a header.

The nodes publish and take serialized bytes (the codecs of ``smrac_ros.ros.system_topics``, see
smrac_ros.ros.cdr); the message-object helpers below are for code that talks to us through ordinary
rclpy messages (tests, tools).
"""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from smrac_ros.ros.cdr import CdrError

LayoutError = CdrError       # a received array that does not match its documented layout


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
