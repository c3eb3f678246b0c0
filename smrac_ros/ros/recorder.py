"""RecorderNode: every topic of a run to one MCAP file, serialized bytes straight to disk."""

from __future__ import annotations

import functools
import time

from rclpy.node import Node
from std_msgs.msg import Empty, UInt64

from smrac_ros.ros.lockstep import LOCKSTEP_QOS, TOPICS
from smrac_ros.ros.cdr import stamp_reader
from smrac_ros.ros.mcap_recorder import McapRecorder


_CLOSING_TOPICS = ("/controller/diagnostics", "/aircraft/state")
PROGRESS_EVERY = 10          # steps between /smrac/recorder_progress reports


class RecorderNode(Node):
    """Subscribes (raw) to every topic of the TOPICS table and writes it to ``path``."""

    def __init__(self, path, steps: int, metadata=None, dt_ns: int = 0, **kw) -> None:
        super().__init__("smrac_recorder", **kw)
        self.recorder = McapRecorder(path, metadata)
        self.steps = steps
        self.dt_ns = int(dt_ns)            # > 0: count stamps that do not follow t + dt_ns (lost messages)
        self.gaps = {t: 0 for t in TOPICS}
        self.last_t = {t: -1 for t in TOPICS}
        self.counts = {t: 0 for t in TOPICS}
        self.on_change = None          # called when the recording completes
        self.first_wall = self.last_wall = None    # monotonic time of the first / last message
        self._subs = []
        # Handshake: the plant starts step 0 only after this says every writer is matched.
        self._ready_pub = self.create_publisher(Empty, "/smrac/recorder_ready", LOCKSTEP_QOS)
        # flow control: the plant stays within a window of the step recorded on every topic
        self._progress_pub = self.create_publisher(UInt64, "/smrac/recorder_progress", LOCKSTEP_QOS)
        self.recorded_through = -1
        self._ready_sent = False
        self._ready_timer = self.create_timer(0.02, self._announce_when_matched)
        for topic, type_name in TOPICS.items():
            self.recorder.add_topic(topic, type_name)
            msg_cls = _message_class(type_name)
            self._subs.append(self.create_subscription(
                msg_cls, topic, functools.partial(self._on, topic, stamp_reader(type_name)), LOCKSTEP_QOS, raw=True))

    def _announce_when_matched(self) -> None:
        if not self._ready_sent and all(sub.get_publisher_count() >= 1 for sub in self._subs):
            self._ready_pub.publish(Empty())
            self._ready_sent = True
            self._ready_timer.cancel()

    def _on(self, topic, read_stamp, data: bytes) -> None:
        t_ns = read_stamp(data)
        self.last_wall = time.monotonic()
        if self.first_wall is None:
            self.first_wall = self.last_wall
        self.recorder.write(topic, data, max(t_ns, 0))
        last = self.last_t[topic]
        if self.dt_ns and t_ns != last + self.dt_ns and last >= 0:
            self.gaps[topic] += 1
        self.last_t[topic] = t_ns
        count = self.counts[topic] = self.counts[topic] + 1
        # Checked on every message, not only on a step's last topic: messages of one step come from
        # several writers in no fixed order, and the plant may be holding for exactly this one.
        # min(counts) - 1 (the step every topic has on file) can only reach the next report when
        # this topic's own count does, or at the end of the run.
        if count - 1 >= self.recorded_through + PROGRESS_EVERY or count >= self.steps + 1:
            through = min(self.counts.values()) - 1
            if through >= self.recorded_through + PROGRESS_EVERY or (through > self.recorded_through and self.complete):
                self.recorded_through = through
                self._progress_pub.publish(UInt64(data=max(through, 0)))
        if self.on_change is not None and count >= self.steps + 1 and topic in _CLOSING_TOPICS and self.complete:
            self.on_change()

    @property
    def complete(self) -> bool:
        """All steps of the run are on file (the last command closes a run)."""
        return self.counts["/controller/diagnostics"] >= self.steps + 1 and \
            self.counts["/aircraft/state"] >= self.steps + 1

    def close(self) -> None:
        self.recorder.close()


def _message_class(type_name: str):
    import importlib
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)
