"""MCAP recording in the ROS 2 profile, streaming serialized bytes straight to the file.

Profile "ros2"; schemas named ``pkg/msg/Type``, encoding ``ros2msg`` with the full concatenated
definitions; message encoding ``cdr``; channel metadata ``offered_qos_profiles``; log_time =
publish_time = the sim time of the message in ns. The writer finalizes on close, and on any
exception inside a ``with`` block, so an interrupted run leaves a readable file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional

from mcap.writer import CompressionType, Writer

_SEP = "=" * 80 + "\n"
_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3Stamped": "std_msgs/Header header\ngeometry_msgs/Vector3 vector\n",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/MultiArrayLayout": "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n",
    "std_msgs/Float64MultiArray": "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock\n",
}
_DEPS = {
    "geometry_msgs/Vector3Stamped": ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Vector3"],
    "std_msgs/Float64MultiArray": ["std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension"],
    "rosgraph_msgs/Clock": ["builtin_interfaces/Time"],
}

# What rosbag2 writes for a reliable, volatile, keep-last publisher (Jazzy YAML form).
RELIABLE_QOS_YAML = (
    "- history: 1\n  depth: 100\n  reliability: 1\n  durability: 2\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n")


def full_definition(type_name: str) -> str:
    """``pkg/Type`` -> the ros2msg text with every nested definition appended."""
    text = _DEFS[type_name]
    for dep in _DEPS.get(type_name, []):
        text += _SEP + f"MSG: {dep}\n" + _DEFS[dep]
    return text


class McapRecorder:
    """Write serialized ROS 2 messages to an MCAP file.

    Parameters
    ----------
    path : path-like
        Output file (its directory must exist and be writable).
    """

    def __init__(self, path, metadata: Optional[Dict[str, str]] = None) -> None:
        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._writer = Writer(self._fh, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="smrac_ros")
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._seq: Dict[str, int] = {}
        self.count = 0
        self._closed = False
        if metadata:
            self._writer.add_metadata("smrac_ros", {k: str(v) for k, v in metadata.items()})

    def add_topic(self, topic: str, type_name: str) -> None:
        """Register ``topic`` of ``pkg/msg/Type`` (or ``pkg/Type``)."""
        pkg, _, name = type_name.replace("/msg/", "/").partition("/")
        short = f"{pkg}/{name}"
        if short not in self._schemas:
            self._schemas[short] = self._writer.register_schema(
                name=f"{pkg}/msg/{name}", encoding="ros2msg", data=full_definition(short).encode())
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[short],
            metadata={"offered_qos_profiles": RELIABLE_QOS_YAML})
        self._seq[topic] = 0

    def write(self, topic: str, data: bytes, t_ns: int) -> None:
        """Append one serialized message with log_time = publish_time = ``t_ns``."""
        self._writer.add_message(channel_id=self._channels[topic], log_time=int(t_ns), data=data,
                                 publish_time=int(t_ns), sequence=self._seq[topic])
        self._seq[topic] += 1
        self.count += 1

    def close(self) -> None:
        """Finalize the file (summary, index, footer); idempotent."""
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
