"""Read a run's MCAP back into a RunRecord (for reports and for the tests)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from mcap.reader import make_reader

from smrac_ros.aircraft import model as ac
from smrac_ros.sim.sampled import RunRecord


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


def record_from_mcap(path, truth: ac.AircraftParams) -> RunRecord:
    """The per-step arrays of a recorded run (same layout as the sampled simulator's)."""
    topics = read_topics(path)
    state = np.array([m.data for _, m in topics["/aircraft/state"]])
    ref = np.array([m.data for _, m in topics["/reference/state"]])
    est = np.array([m.data for _, m in topics["/controller/estimates"]])
    diag = np.array([m.data for _, m in topics["/controller/diagnostics"]])
    surf = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in topics["/controller/surfaces"]])
    n = min(len(state), len(ref), len(est), len(diag), len(surf))
    surfaces = np.vstack([state[1:n, 9:12], state[n - 1:n, 9:12]]) if n else np.zeros((0, 3))
    return RunRecord(t=state[:n, 0] * 1e-9, x=state[:n, 1:9], ref=ref[:n, 1:], u=surf[:n], surfaces=surfaces,
                     A_hat=est[:n, 1:31].reshape(-1, 3, 10), B_hat=est[:n, 31:40].reshape(-1, 3, 3),
                     diagnostics=diag[:n, 1:], A_true=ac.a_matrix(truth), B_true=ac.b_matrix(truth))
