"""RecorderNode: every topic of a run to one MCAP file, serialized bytes straight to disk."""

from __future__ import annotations

import functools
import time

from rclpy.node import Node
from std_msgs.msg import UInt64

from smrac_ros.ros.lockstep import LOCKSTEP_QOS, ReadyAnnouncer
from smrac_ros.ros.cdr import stamp_reader
from smrac_ros.ros.mcap_recorder import McapRecorder


PROGRESS_EVERY = 10          # steps between /smrac/recorder_progress reports


class RecorderNode(Node):
    """Subscribes (raw) to every topic of a run and writes it to ``path``.

    ``topics`` ({topic: type name}) are the run's system's (``smrac_ros.ros.system_topics.SystemTopics.table``).
    A lockstep run is complete when every topic has every step: a step's messages come from several
    writers in no fixed order, so no one topic's last message can be taken to close it.
    """

    def __init__(self, path, steps: int, metadata, topics, dt_ns: int = 0, paced: bool = False, **kw) -> None:
        super().__init__("smrac_recorder", **kw)
        # paced (run_all --real-time): the controller and the reference act on their timers, so a
        # run is complete when the plant's /clock has every step; other topics have what came
        self.paced = bool(paced)
        self.recorder = McapRecorder(path, metadata)
        self.steps = steps
        self.dt_ns = int(dt_ns)            # > 0: count stamps that do not follow t + dt_ns (lost messages)
        # per topic: [last stamp, messages, gaps]; read through .counts / .gaps
        self._topic_state = {t: [-1, 0, 0] for t in topics}
        self.on_change = None          # called when the recording completes
        self.first_wall = self.last_wall = None    # monotonic time of the first message / last report or the end
        self._subs = []
        # flow control: the plant stays within a window of the step recorded on every topic
        self._progress_pub = self.create_publisher(UInt64, "/smrac/recorder_progress", LOCKSTEP_QOS)
        self.recorded_through = -1
        for topic, type_name in topics.items():
            self.recorder.add_topic(topic, type_name)
            msg_cls = _message_class(type_name)
            self._subs.append(self.create_subscription(
                msg_cls, topic, functools.partial(self._on, stamp_reader(type_name), self.recorder.writer(topic),
                                                  self._topic_state[topic]), LOCKSTEP_QOS, raw=True))
        # The start handshake: the plant starts step 0 only after this says every writer is matched.
        self.ready_announcer = ReadyAnnouncer(self, "recorder", self._subs)

    @property
    def counts(self):
        """{topic: messages recorded}."""
        return {t: st[1] for t, st in self._topic_state.items()}

    @property
    def gaps(self):
        """{topic: stamps that did not follow the previous one by dt_ns (lost messages)}."""
        return {t: st[2] for t, st in self._topic_state.items()}

    def _on(self, read_stamp, write, state, data: bytes) -> None:
        t_ns = read_stamp(data)
        if self.first_wall is None:
            self.first_wall = time.monotonic()
            self.ready_announcer.stop()          # the run has started
        write(data, t_ns if t_ns > 0 else 0)
        if self.dt_ns and t_ns != state[0] + self.dt_ns and state[0] >= 0:
            state[2] += 1
        state[0] = t_ns
        count = state[1] = state[1] + 1
        # Checked on every message, not only on a step's last topic: messages of one step come from
        # several writers in no fixed order, and the plant may be holding for exactly this one.
        # min(counts) - 1 (the step every topic has on file) can only reach the next report when
        # this topic's own count does, or at the end of the run.
        if count - 1 >= self.recorded_through + PROGRESS_EVERY or count >= self.steps + 1:
            through = min(st[1] for st in self._topic_state.values()) - 1
            if through >= self.recorded_through + PROGRESS_EVERY or (through > self.recorded_through and self.complete):
                self.recorded_through = through
                self.last_wall = time.monotonic()
                self._progress_pub.publish(UInt64(data=max(through, 0)))
            if count >= self.steps + 1 and self.complete:
                self.last_wall = time.monotonic()
                if self.on_change is not None:
                    self.on_change()

    @property
    def complete(self) -> bool:
        """All steps of the run are on file: on every topic (lockstep), or the plant's /clock (paced)."""
        return self.steps_recorded >= self.steps + 1

    @property
    def steps_recorded(self) -> int:
        """Steps every topic has on file (the /clock ticks of a paced run): a run interrupted mid-step
        may hold a step's state but not yet its truth, and that step is not on file."""
        if self.paced:
            return self._topic_state["/clock"][1]
        return min(st[1] for st in self._topic_state.values())

    @property
    def phase(self) -> str:
        """Where the run is: 'discovery' (no step recorded yet), 'stepping', or 'complete'."""
        if self.complete:
            return "complete"
        return "discovery" if self.first_wall is None else "stepping"

    def close(self, end_metadata=None) -> None:
        """Finalize the MCAP file, with ``end_metadata`` (how the run ended) as its last metadata."""
        self.recorder.close(end_metadata)


def _message_class(type_name: str):
    import importlib
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)
