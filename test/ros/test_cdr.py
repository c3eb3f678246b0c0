"""Our CDR codecs against rclpy's own serializer (the bytes every other ROS 2 tool expects)."""

import struct

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from smrac_ros.ros import cdr
from smrac_ros.ros.conversions import labelled_array, time_msg, vector3_stamped
from support.topics import WIRE

RNG = np.random.default_rng(3)
STAMPS = (0, 10_000_000, 999_999_999, 1_000_000_000, 123_456_789_012)


@pytest.mark.parametrize("topic", [t for t, c in WIRE.items() if isinstance(c, cdr.Vector3StampedCodec)])
def test_vector3_stamped_encoder_is_what_rclpy_reads(topic):
    codec = WIRE[topic]
    for t_ns in STAMPS:
        xyz = RNG.normal(size=3).tolist()
        data = codec.encode(t_ns, *xyz)
        msg = deserialize_message(data, Vector3Stamped)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(t_ns, 1_000_000_000)
        assert msg.header.frame_id == codec.frame_id
        assert [msg.vector.x, msg.vector.y, msg.vector.z] == xyz
        # same size as rclpy's own bytes (its padding bytes are left uninitialised, ours are 0)
        assert len(data) == len(serialize_message(msg)) == codec.size
        assert cdr.decode_vector3_stamped(serialize_message(msg)) == (t_ns, codec.frame_id, tuple(xyz))


@pytest.mark.parametrize("topic", [t for t, c in WIRE.items() if isinstance(c, cdr.LabelledArrayCodec)])
def test_labelled_array_encoder_and_decoder_match_rclpy(topic):
    codec = WIRE[topic]
    n = len(codec.layout) - 1
    for t_ns in STAMPS:
        values = RNG.normal(size=n).tolist()
        data = codec.encode(t_ns, values)
        msg = deserialize_message(data, Float64MultiArray)
        assert msg.layout.dim[0].label == ",".join(codec.layout)
        assert (msg.layout.dim[0].size, msg.layout.dim[0].stride, msg.layout.data_offset) == (n + 1, n + 1, 0)
        assert list(msg.data) == [float(t_ns)] + values
        theirs = serialize_message(labelled_array(codec.layout, t_ns, values))
        assert len(data) == len(theirs) == codec.size
        t, got = codec.decode(theirs)
        assert t == t_ns and got.tolist() == values
        assert cdr.stamp_reader("std_msgs/msg/Float64MultiArray")(theirs) == t_ns


def test_clock_encoder_and_stamp_decoder():
    for t_ns in STAMPS:
        data = cdr.encode_clock(t_ns)
        assert deserialize_message(data, Clock).clock == time_msg(t_ns)
        assert data == serialize_message(Clock(clock=time_msg(t_ns)))        # no padding in a Clock
        assert cdr.decode_stamp(data) == cdr.stamp_reader("rosgraph_msgs/msg/Clock")(data) == t_ns
        assert cdr.decode_stamp(serialize_message(vector3_stamped(t_ns, "f", (1, 2, 3)))) == t_ns


def test_big_endian_messages_decode():
    """A big-endian writer (encapsulation 00 00) is read field by field with '>' order."""
    frame = b"surfaces\x00"
    v3 = b"\x00\x00\x00\x00" + struct.pack(">iII", 12, 5, len(frame)) + frame + b"\x00" * 3 + struct.pack(">3d", 1, 2, 3)
    assert cdr.decode_vector3_stamped(v3) == (12_000_000_005, "surfaces", (1.0, 2.0, 3.0))
    label = b"t_ns,a\x00"
    arr = (b"\x00\x00\x00\x00" + struct.pack(">II", 1, len(label)) + label + b"\x00"
           + struct.pack(">IIII", 2, 2, 0, 2) + struct.pack(">2d", 30_000_000, 7.5))
    labels, data = cdr.decode_float64_multi_array(arr)
    assert labels == "t_ns,a" and data.tolist() == [30_000_000.0, 7.5]
    assert cdr.LabelledArrayCodec(("t_ns", "a")).decode(arr)[0] == 30_000_000
    assert cdr.stamp_reader("std_msgs/msg/Float64MultiArray")(arr) == 30_000_000


@pytest.mark.parametrize("data, words", [
    (b"", "not a CDR message"),
    (b"\x07\x07\x00\x00" + bytes(40), "not a CDR message"),
    (cdr.encode_clock(5)[:6], "truncated stamp"),
])
def test_malformed_bytes_are_refused_with_a_reason(data, words):
    with pytest.raises(cdr.CdrError, match=words):
        cdr.decode_stamp(data)


def test_truncated_vector3_and_array_are_refused():
    v = WIRE["/controller/surfaces"].encode(0, 1.0, 2.0, 3.0)
    with pytest.raises(cdr.CdrError, match="malformed Vector3Stamped"):
        cdr.decode_vector3_stamped(v[:-8])
    a = WIRE["/aircraft/state"].encode(0, [0.0] * 11)
    with pytest.raises(cdr.CdrError, match="truncated Float64MultiArray"):
        cdr.decode_float64_multi_array(a[:-8])
