"""Read a run's MCAP back: validation, the recorded scenario, raw messages, a RunRecord."""

from __future__ import annotations

import fnmatch
from collections import defaultdict
from pathlib import Path
from typing import Iterable, Iterator, Optional, Sequence, Tuple

import numpy as np
from mcap.reader import make_reader

from smrac_ros.ros.mcap_recorder import RUN_END_METADATA
from smrac_ros.systems import RunRecord


class RecordingError(ValueError):
    """A file that is not a complete, readable MCAP recording of ours (one-line message)."""


def check_recording(path) -> dict:
    """Open ``path`` and read its summary; returns {topic: schema name}.

    Raises
    ------
    RecordingError
        Missing file, not MCAP, truncated (no summary/footer), or no channels.
    """
    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"{p}: no such file")
    try:
        with open(p, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception as exc:          # the mcap library raises several unrelated types here
        raise RecordingError(f"{p}: not a readable MCAP file (truncated or not MCAP: "
                             f"{type(exc).__name__})") from None
    if summary is None or not summary.channels:
        raise RecordingError(f"{p}: MCAP file without a summary or channels (truncated recording?)")
    return {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}


def _metadata(path, name: str) -> Iterator[dict]:
    """The ``name`` metadata records of ``path`` ({key: value} each) in file order, read as they are asked for."""
    with open(path, "rb") as fh:
        for meta in make_reader(fh).iter_metadata():
            if meta.name == name:
                yield meta.metadata


def recorded_scenario(path):
    """The Scenario the run was made with (stored in the file's ``smrac_ros`` metadata)."""
    from smrac_ros.scenario import Scenario
    check_recording(path)
    for meta in _metadata(path, "smrac_ros"):
        if "scenario" in meta:
            return Scenario.from_yaml_text(meta["scenario"], f"{path} (recorded scenario)")
    raise RecordingError(f"{path}: no smrac_ros scenario metadata (not recorded by run_all?)")


def run_end(path) -> dict:
    """How the run that made ``path`` ended: the ``smrac_ros_run_end`` metadata run_all writes as it
    closes the file ({'phase': 'discovery' | 'stepping' | 'complete', 'exit_status': ..., 'steps_recorded':
    ...}, all strings); {} for a recording made before run_all wrote it, or by another tool."""
    end = next(_metadata(path, RUN_END_METADATA), None)
    return {} if end is None else dict(end)


def _no_messages(path, topic: str) -> RecordingError:
    """The error for a topic without messages: a run stopped before its first step says so."""
    end = run_end(path)
    if end.get("phase") == "discovery":
        return RecordingError(f"{path}: interrupted before the first step (the run stopped during discovery, exit "
                              f"status {end.get('exit_status', '?')}): no step was recorded")
    return RecordingError(f"{path}: no messages on {topic}")


def select_topics(available: Iterable[str], include: Optional[Sequence[str]] = None,
                  exclude: Optional[Sequence[str]] = None) -> list:
    """Topics matching any ``include`` pattern (all if None) and no ``exclude`` pattern (fnmatch)."""
    out = []
    for t in available:
        if include and not any(fnmatch.fnmatchcase(t, pat) for pat in include):
            continue
        if exclude and any(fnmatch.fnmatchcase(t, pat) for pat in exclude):
            continue
        out.append(t)
    return sorted(out)


def iter_raw(path, topics: Optional[Sequence[str]] = None) -> Iterator[Tuple[int, str, bytes]]:
    """(log_time_ns, topic, serialized bytes) in log-time order (file order for equal times)."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for _schema, channel, message in reader.iter_messages(topics=list(topics) if topics else None,
                                                              log_time_order=True):
            yield message.log_time, channel.topic, message.data


def read_topics(path):
    """{topic: [(log_time_ns, deserialized message), ...]} using rclpy's deserializer."""
    from rclpy.serialization import deserialize_message
    from smrac_ros.ros.recorder import _message_class
    out = defaultdict(list)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        classes = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic not in classes:
                classes[channel.topic] = _message_class(schema.name)
            out[channel.topic].append((message.log_time, deserialize_message(message.data, classes[channel.topic])))
    return out


def record_from_mcap(path, sc=None) -> RunRecord:
    """A recorded run of any system as the in-process loop's ``RunRecord`` (topics and layouts:
    ``smrac_ros.ros.system_topics``); ``sc``: its scenario, by default the recorded one.

    x, eta and the actuators' positions are the truth's (``/<system>/truth``, or the state topic of a
    recording without one: the law then saw the truth), ``measured`` what the law was given
    (``/<system>/state``). The state stamped t_k+1 carries where the actuators are at t_k+1, which
    is what they gave over [t_k, t_k+1) (the last is repeated). A run that lost control is marked
    (``meta["status"]`` diverged); the report cuts it there (``smrac_ros.systems.within_control``).
    """
    from smrac_ros.ros.system_topics import SystemTopics
    from smrac_ros.systems import system_of
    sc = recorded_scenario(path) if sc is None else sc
    system = system_of(sc)
    objects = system.build(sc)                 # the truth's A, B (a run is deterministic in its scenario)
    t = SystemTopics.of_run(system, objects)
    topics = read_topics(path)
    for needed in (t.state, "/reference/state", "/controller/estimates", t.command):
        if not topics.get(needed):
            raise _no_messages(path, needed)
    measured = np.array([m.data for _, m in topics[t.state]])
    state = np.array([m.data for _, m in topics[t.truth]]) if topics.get(t.truth) else measured
    ref = np.array([m.data for _, m in topics["/reference/state"]])
    est = np.array([m.data for _, m in topics["/controller/estimates"]])
    diag = [m.data for _, m in topics.get("/controller/diagnostics", ())]
    u = np.array([[m.vector.x, m.vector.y, m.vector.z] if t.vectors else list(m.data)[1:] for _, m in topics[t.command]])
    for topic, arr, width in ((t.state, measured, len(t.state_layout())),
                              ("/reference/state", ref, len(t.reference_layout())),
                              ("/controller/estimates", est, len(t.estimates_layout()))):
        if arr.shape[1] != width:
            raise RecordingError(f"{path}: {topic} has {arr.shape[1]} numbers per message; the recorded scenario's "
                                 f"{system.name} needs {width}")
    n, m, n_u = system.n, len(system.eta_labels), len(system.input_labels)
    steps = min(len(state), len(measured), len(ref), len(est), len(u), len(diag) if diag else len(u))
    x, eta, applied = state[:steps, 1:1 + 2 * n], state[:steps, 1 + 2 * n:1 + 2 * n + m], state[:steps, 1 + 2 * n + m:]
    applied = np.vstack([applied[1:], applied[-1:]]) if steps else applied
    p = t.p
    error = np.array([system.error(xk, rk) if np.all(np.isfinite(xk)) else np.inf for xk, rk in zip(x, ref[:steps, 1:])])
    status = "ok" if np.all(error <= system.departure) else "diverged"
    meta = {"scenario": sc["scenario.name"], "system": system.name, "dt": sc.dt_ns * 1e-9, "status": status}
    meta.update(system.describe(sc) if system.describe is not None else {})
    meta.update(objects.meta)
    diagnostics = np.array(diag[:steps])[:, 1:] if diag else np.zeros((steps, 0))
    return RunRecord(t=state[:steps, 0] * 1e-9, x=x, eta=eta, ref=ref[:steps, 1:], u=u[:steps], applied=applied,
                     A_hat=est[:steps, 1:1 + n * p].reshape(-1, n, p), B_hat=est[:steps, 1 + n * p:].reshape(-1, n, n_u),
                     A_true=objects.A_true, B_true=objects.B_true, error=error,
                     measured=measured[:steps, 1:], diagnostics=diagnostics, meta=meta)
