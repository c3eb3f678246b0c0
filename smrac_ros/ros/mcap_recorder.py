"""MCAP recording in the ROS 2 profile, streaming serialized bytes straight to the file.

Profile "ros2"; schemas named ``pkg/msg/Type``, encoding ``ros2msg`` with the full concatenated
definitions; message encoding ``cdr``; channel metadata ``offered_qos_profiles``; log_time =
publish_time = the sim time of the message in ns. The writer finalizes on close, and on any
exception inside a ``with`` block, so an interrupted run leaves a readable file.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)

MAGIC = b"\x89MCAP0\r\n"
CHUNK_BYTES = 1 << 20            # uncompressed chunk size, as the mcap library's default
_MESSAGE = struct.Struct("<BQHIQQ")   # Message record: opcode, length, channel, sequence, log/publish time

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


RUN_END_METADATA = "smrac_ros_run_end"     # how a run ended, written as the file is closed


class McapRecorder:
    """Write serialized ROS 2 messages to an MCAP file, streaming, in chunks with message indexes.

    The mcap library's ``Writer`` costs ~4 us per message here (a record object, a stream write
    per field); a lockstep step has 12 messages. So message records are packed straight into the
    chunk buffer (one ``struct.pack`` each), message indexes likewise (one pack per channel and
    chunk), and everything else -- header, schemas, channels, chunks, chunk indexes, statistics,
    metadata, summary offsets, footer -- is written with the mcap library's own record classes. Tests read the files back with the mcap
    reader (indexed and streaming) and with rosbags.

    Parameters
    ----------
    path : path-like
        Output file (its directory must exist and be writable).
    metadata : dict, optional
        One Metadata record named ``smrac_ros``.
    """

    def __init__(self, path, metadata: Optional[Dict[str, str]] = None) -> None:
        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._closed = False
        self._schemas: Dict[str, Schema] = {}
        self._channels: Dict[str, Channel] = {}
        self._seq: Dict[int, int] = {}          # per channel: next sequence = messages written
        self._chunk_indexes: List[ChunkIndex] = []
        self._metadata_indexes: List[MetadataIndex] = []
        self._start = self._end = None           # log-time range of the whole file
        self._new_chunk()
        self._fh.write(MAGIC)
        self._write_records([Header(profile="ros2", library="smrac_ros")])
        if metadata:
            offset = self._fh.tell()
            length = self._write_records([Metadata(name="smrac_ros", metadata={k: str(v) for k, v in metadata.items()})])
            self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name="smrac_ros"))

    def _write_records(self, records) -> int:
        """Serialize ``records`` with mcap's RecordBuilder to the file; returns the bytes written."""
        builder = RecordBuilder()
        for r in records:
            r.write(builder)
        data = builder.end()
        self._fh.write(data)
        return len(data)

    @property
    def count(self) -> int:
        """Messages written so far."""
        return sum(self._seq.values())

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._chunk_index: Dict[int, List[Tuple[int, int]]] = {}
        self._chunk_start = self._chunk_end = None

    def add_topic(self, topic: str, type_name: str) -> None:
        """Register ``topic`` of ``pkg/msg/Type`` (or ``pkg/Type``)."""
        pkg, _, name = type_name.replace("/msg/", "/").partition("/")
        short = f"{pkg}/{name}"
        new = []
        if short not in self._schemas:
            self._schemas[short] = Schema(id=len(self._schemas) + 1, name=f"{pkg}/msg/{name}", encoding="ros2msg",
                                          data=full_definition(short).encode())
            new.append(self._schemas[short])
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding="cdr",
                          schema_id=self._schemas[short].id, metadata={"offered_qos_profiles": RELIABLE_QOS_YAML})
        self._channels[topic] = channel
        self._seq[channel.id] = 0
        # in the data section before any message (a streaming reader meets them first) and again
        # in the summary
        self._write_records(new + [channel])

    def write(self, topic: str, data: bytes, t_ns: int) -> None:
        """Append one serialized message with log_time = publish_time = ``t_ns``."""
        self._write(self._channels[topic].id, data, t_ns)

    def writer(self, topic: str):
        """``write(data, t_ns)`` for one registered topic (the recorder's per-message call)."""
        cid = self._channels[topic].id
        return lambda data, t_ns: self._write(cid, data, t_ns)

    def _write(self, cid: int, data: bytes, t_ns: int) -> None:
        chunk = self._chunk
        index = self._chunk_index.get(cid)
        if index is None:
            index = self._chunk_index[cid] = []
        index.append((t_ns, len(chunk)))
        seq = self._seq[cid]
        chunk += _MESSAGE.pack(0x05, 22 + len(data), cid, seq, t_ns, t_ns)
        chunk += data
        self._seq[cid] = seq + 1
        if self._chunk_start is None:
            self._chunk_start = self._chunk_end = t_ns
        elif t_ns < self._chunk_start:
            self._chunk_start = t_ns
        elif t_ns > self._chunk_end:
            self._chunk_end = t_ns
        if len(chunk) >= CHUNK_BYTES:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """Write the chunk in progress and its message indexes (as mcap's Writer lays them out)."""
        if self._chunk_start is None:
            return
        data = bytes(self._chunk)
        chunk_offset = self._fh.tell()
        chunk_length = self._write_records([Chunk(compression="", data=data, message_start_time=self._chunk_start,
                                                  message_end_time=self._chunk_end,
                                                  uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))])
        index_offsets, pos, parts = {}, chunk_offset + chunk_length, []
        for cid, records in self._chunk_index.items():
            # MessageIndex record: opcode, length, channel_id, then (log_time, offset) pairs
            index_offsets[cid] = pos
            flat = [v for pair in records for v in pair]
            part = struct.pack(f"<BQHI{len(flat)}Q", 0x07, 6 + 8 * len(flat), cid, 8 * len(flat), *flat)
            parts.append(part)
            pos += len(part)
        index_data = b"".join(parts)
        self._fh.write(index_data)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=index_offsets, message_index_length=len(index_data),
            compression="", compressed_size=len(data), uncompressed_size=len(data)))
        self._start = self._chunk_start if self._start is None else min(self._start, self._chunk_start)
        self._end = self._chunk_end if self._end is None else max(self._end, self._chunk_end)
        self._new_chunk()

    def close(self, end_metadata: Optional[Dict[str, str]] = None) -> None:
        """Finalize the file (last chunk, summary, summary offsets, footer); idempotent.

        ``end_metadata``: a second Metadata record, named ``smrac_ros_run_end``, written after the
        last message (how the run ended; ``smrac_ros.tools.mcap_run.run_end`` reads it back).
        """
        if self._closed:
            return
        self._closed = True
        try:
            self._finish_chunk()
            if end_metadata:
                offset = self._fh.tell()
                length = self._write_records([Metadata(name=RUN_END_METADATA,
                                                       metadata={k: str(v) for k, v in end_metadata.items()})])
                self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=RUN_END_METADATA))
            self._write_records([DataEnd(data_section_crc=0)])
            summary_start = self._fh.tell()
            groups = [(Opcode.SCHEMA, list(self._schemas.values())), (Opcode.CHANNEL, list(self._channels.values())),
                      (Opcode.STATISTICS, [Statistics(
                          message_count=self.count, schema_count=len(self._schemas),
                          channel_count=len(self._channels), attachment_count=0,
                          metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
                          message_start_time=self._start or 0, message_end_time=self._end or 0,
                          channel_message_counts=dict(self._seq))]),
                      (Opcode.CHUNK_INDEX, self._chunk_indexes), (Opcode.METADATA_INDEX, self._metadata_indexes)]
            builder, offsets = RecordBuilder(), []
            for opcode, records in groups:
                start = builder.count
                for r in records:
                    r.write(builder)
                if records:
                    offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                                 group_length=builder.count - start))
            summary_offset_start = summary_start + builder.count
            for o in offsets:
                o.write(builder)
            summary = builder.end()
            crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start),
                             zlib.crc32(summary))
            self._fh.write(summary)
            self._write_records([Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                                        summary_crc=crc)])
            self._fh.write(MAGIC)
        finally:
            self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
