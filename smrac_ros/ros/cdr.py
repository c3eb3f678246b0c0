"""CDR (XCDR1) encoding and decoding of the four message types on our topics, in pure Python.

Why: in rclpy, turning a Python message object into its C form and back costs about three times
what Fast DDS needs to move the bytes (measured here: 26 us per Vector3Stamped round trip with
message objects, 6.5 us with serialized bytes on both ends). Our messages have fixed shapes, so
each one is a precomputed prefix plus ``struct.pack`` of its numbers; publishers hand the bytes to
``Publisher.publish`` (rclpy's ``publish_raw``) and subscriptions are created with ``raw=True``.

The bytes are exactly what ``rclpy.serialization.serialize_message`` produces for the same
message (test/ros/test_cdr.py holds every encoder to that), so recordings, ``ros2 topic echo`` and
any subscriber using message objects see ordinary messages.

Layout reminder (OMG CDR as used by ROS 2): a 4-byte encapsulation header (``00 01 00 00`` =
little-endian), then fields aligned to their size measured from the end of that header; a string
is a uint32 length counting its NUL, the bytes, and the NUL; a sequence is a uint32 count then
the elements.
"""

from __future__ import annotations

import math
import struct
from typing import Sequence, Tuple

import numpy as np

_HEADER_LE = b"\x00\x01\x00\x00"
_NS = 1_000_000_000


class CdrError(ValueError):
    """Serialized bytes that are not a well-formed message of the expected type."""


def _pad(offset: int, align: int) -> int:
    """Padding after ``offset`` (measured from the end of the encapsulation header)."""
    return (-offset) % align


def _string(text: str, offset: int) -> Tuple[bytes, int]:
    """A CDR string at body ``offset``: its bytes and the offset after it."""
    raw = text.encode() + b"\x00"
    return struct.pack("<I", len(raw)) + raw, offset + 4 + len(raw)


# ---------------------------------------------------------------------------------------------
# encoders

_CLOCK = struct.Struct("<4siI")


def encode_clock(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``t_ns`` (int, >= 0)."""
    return _CLOCK.pack(_HEADER_LE, t_ns // _NS, t_ns % _NS)


class Vector3StampedCodec:
    """geometry_msgs/Vector3Stamped with one fixed ``frame_id``.

    Parameters
    ----------
    frame_id : str
        The header's frame, the same on every message of a topic.
    """

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        text, end = _string(frame_id, 8)                   # after stamp.sec, stamp.nanosec
        gap = _pad(end, 8)
        # stamp | frame_id | padding | x y z
        self._struct = struct.Struct(f"<4siI{len(text)}s{gap}x3d")
        self._text = text
        self.size = self._struct.size

    def encode(self, t_ns: int, x: float, y: float, z: float) -> bytes:
        """The message stamped ``t_ns`` with vector (x, y, z)."""
        return self._struct.pack(_HEADER_LE, t_ns // _NS, t_ns % _NS, self._text, x, y, z)


class LabelledArrayCodec:
    """std_msgs/Float64MultiArray in our labelled layout (see smrac_ros.ros.conversions).

    One dimension whose label is the comma-separated element labels, ``size = stride = n``,
    ``data_offset = 0``, and ``n`` doubles of which ``data[0]`` is the sim time in ns.

    Parameters
    ----------
    layout : sequence of str
        The element labels, ``layout[0] == "t_ns"``.
    """

    def __init__(self, layout: Sequence[str]) -> None:
        self.layout = tuple(layout)
        n = len(self.layout)
        body = struct.pack("<I", 1)                         # dim: sequence of one
        label, off = _string(",".join(self.layout), 4)
        body += label + b"\x00" * _pad(off, 4)
        off += _pad(off, 4)
        body += struct.pack("<III", n, n, 0)                # size, stride, data_offset
        off += 12
        body += struct.pack("<I", n)                        # data: sequence of n doubles
        off += 4
        body += b"\x00" * _pad(off, 8)
        self.prefix = _HEADER_LE + body
        self._values = struct.Struct(f"<{n}d")
        self.size = len(self.prefix) + self._values.size

    def encode(self, t_ns: int, values: Sequence[float]) -> bytes:
        """The message for step ``t_ns`` with ``values`` (the n - 1 elements after t_ns)."""
        return self.prefix + self._values.pack(t_ns, *values)

    def decode(self, data: bytes) -> Tuple[int, np.ndarray]:
        """``(t_ns, values)`` of a received message, validated against this layout.

        Raises
        ------
        CdrError
            Wrong element count or labels, non-finite values, or a t_ns that is not a
            non-negative integer; the message says which.
        """
        if len(data) == self.size and data.startswith(self.prefix):
            values = self._values.unpack_from(data, len(self.prefix))
        else:                                               # another layout, or big-endian
            labels, arr = decode_float64_multi_array(data)
            if arr.size != len(self.layout):
                raise CdrError(f"expected {len(self.layout)} elements ({self.layout[1]}..), got {arr.size}")
            if labels != ",".join(self.layout):
                raise CdrError(f"layout label {labels[:60]!r} is not the documented one ({self.layout[1]}..)")
            values = tuple(arr.tolist())
        if not all(map(math.isfinite, values)):
            raise CdrError(f"non-finite values in {[n for n, v in zip(self.layout, values) if not math.isfinite(v)]}")
        t = values[0]
        if t < 0 or t != math.floor(t):
            raise CdrError(f"t_ns must be a non-negative integer, got {t}")
        return int(t), np.array(values[1:])


# ---------------------------------------------------------------------------------------------
# decoders (any well-formed message of the type; both byte orders)

def _endian(data: bytes) -> str:
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise CdrError(f"not a CDR message (encapsulation {bytes(data[:4]).hex() or 'empty'})")
    return "<" if data[1] == 1 else ">"


def decode_stamp(data: bytes) -> int:
    """The ``builtin_interfaces/Time`` that opens a Clock or a Vector3Stamped, in ns."""
    e = _endian(data)
    try:
        sec, nsec = struct.unpack_from(e + "iI", data, 4)
    except struct.error as exc:
        raise CdrError(f"truncated stamp ({len(data)} bytes)") from exc
    return sec * _NS + nsec


def decode_vector3_stamped(data: bytes) -> Tuple[int, str, Tuple[float, float, float]]:
    """``(t_ns, frame_id, (x, y, z))`` of a serialized geometry_msgs/Vector3Stamped."""
    e = _endian(data)
    try:
        sec, nsec, n = struct.unpack_from(e + "iII", data, 4)
        off = 12 + n
        frame = bytes(data[4 + 12:4 + off - 1]).decode()
        off += _pad(off, 8)
        xyz = struct.unpack_from(e + "3d", data, 4 + off)
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"malformed Vector3Stamped ({len(data)} bytes): {exc}") from exc
    return sec * _NS + nsec, frame, xyz


def decode_float64_multi_array(data: bytes) -> Tuple[str, np.ndarray]:
    """``(labels of dim 0 or '', data)`` of a serialized std_msgs/Float64MultiArray."""
    e = _endian(data)
    try:
        (ndim,) = struct.unpack_from(e + "I", data, 4)
        off, first_label = 4, ""
        for i in range(ndim):
            (n,) = struct.unpack_from(e + "I", data, 4 + off)
            label = bytes(data[4 + off + 4:4 + off + 4 + n - 1]).decode()
            if i == 0:
                first_label = label
            off += 4 + n
            off += _pad(off, 4) + 8                     # size, stride
        off += 4                                        # data_offset
        (count,) = struct.unpack_from(e + "I", data, 4 + off)
        off += 4
        off += _pad(off, 8) if count else 0
        if 4 + off + 8 * count > len(data):
            raise CdrError(f"truncated Float64MultiArray: {count} values announced, {len(data)} bytes")
        arr = np.frombuffer(data, dtype=e + "f8", count=count, offset=4 + off) if count else np.zeros(0)
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"malformed Float64MultiArray ({len(data)} bytes): {exc}") from exc
    return first_label, arr.astype(float, copy=False)


def _array_stamp(data: bytes) -> int:
    """t_ns = data[0] of one of our Float64MultiArray layouts, by offset arithmetic (-1: none).

    The usual case (little-endian, one dimension) skips parsing the whole message; anything else
    goes through :func:`decode_float64_multi_array`.
    """
    if data[:4] == _HEADER_LE and len(data) >= 16 and _U32.unpack_from(data, 4)[0] == 1:
        off = 8 + _U32.unpack_from(data, 8)[0]             # body offset after dim[0].label
        off += _pad(off, 4) + 12                            # size, stride, data_offset
        if 4 + off + 4 <= len(data):
            count = _U32.unpack_from(data, 4 + off)[0]
            off += 4
            off += _pad(off, 8)
            if count and 4 + off + 8 <= len(data):
                t = _F64.unpack_from(data, 4 + off)[0]
                return int(t) if math.isfinite(t) else -1
    _, arr = decode_float64_multi_array(data)
    return int(arr[0]) if arr.size and math.isfinite(arr[0]) else -1


_U32, _F64 = struct.Struct("<I"), struct.Struct("<d")


def stamp_reader(type_name: str):
    """``f(data) -> t_ns``: the sim time of a serialized message of ``type_name`` on our topics.

    Clock and Vector3Stamped open with a Time; our Float64MultiArray layouts carry t_ns in
    data[0] (-1 when the array is empty). The recorder resolves one per topic, once.
    """
    return _array_stamp if type_name.endswith("Float64MultiArray") else decode_stamp
