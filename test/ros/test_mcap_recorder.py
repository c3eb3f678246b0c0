"""The streaming MCAP writer read back by the mcap library (indexed, streaming, CRCs) and rosbags."""

import os
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from smrac_ros.ros import mcap_recorder
from smrac_ros.scenario import Scenario
from support.topics import topics_of

REPO = Path(__file__).resolve().parents[2]
TOPICS = topics_of(Scenario.from_yaml(REPO / "config" / "paper_disturbed.yaml")).table()     # the aircraft's


def _record(path, steps, chunk_bytes, monkeypatch, fail_at=None):
    """Write ``steps`` lockstep steps of random payloads, a step's topics in a shuffled order."""
    monkeypatch.setattr(mcap_recorder, "CHUNK_BYTES", chunk_bytes)
    sent = []
    rng = __import__("random").Random(5)
    with mcap_recorder.McapRecorder(path, {"scenario": "duration: 1"}) as rec:
        for topic, type_name in TOPICS.items():
            rec.add_topic(topic, type_name)
        for k in range(steps):
            if k == fail_at:
                raise RuntimeError("run failed")
            topics = list(TOPICS)
            rng.shuffle(topics)
            for topic in topics:
                data = b"\x00\x01\x00\x00" + os.urandom(rng.randrange(8, 300))
                rec.write(topic, data, k * 10_000_000)
                sent.append((topic, k * 10_000_000, data))
    return sent


@pytest.mark.parametrize("chunk_bytes", [512, 1 << 20])          # many chunks, one chunk
def test_every_message_reads_back_indexed_and_streaming_with_valid_crcs(tmp_path, monkeypatch, chunk_bytes):
    path = tmp_path / "run.mcap"
    sent = _record(path, 200, chunk_bytes, monkeypatch)
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        got = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        profile = reader.get_header().profile
    assert profile == "ros2"
    assert metadata == {"smrac_ros": {"scenario": "duration: 1"}}
    assert summary.statistics.message_count == len(sent)
    assert set(summary.statistics.channel_message_counts.values()) == {200}
    assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (0, 199 * 10_000_000)
    assert (len(summary.chunk_indexes) > 1) == (chunk_bytes == 512)
    assert [t for _, t, _ in got] == sorted(t for _, t, _ in sent)            # log-time order from the index
    assert sorted(got) == sorted(sent)
    with open(path, "rb") as fh:                                             # no index: records in order
        streamed = [r for r in StreamReader(fh, validate_crcs=True).records if isinstance(r, Message)]
    assert len(streamed) == len(sent)
    by_channel = {}
    for r in streamed:
        by_channel.setdefault(r.channel_id, []).append(r.sequence)
    assert all(seq == list(range(200)) for seq in by_channel.values())


def test_a_failed_run_still_leaves_a_finalized_readable_file(tmp_path, monkeypatch):
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError, match="run failed"):
        _record(path, 100, 2048, monkeypatch, fail_at=60)
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as bag:
        assert sum(1 for _ in bag.messages()) == 60 * len(TOPICS)


def test_foxglove_layout_plots_only_recorded_fields_with_the_labels_they_carry():
    """config/foxglove_layout.json: every plotted path is a recorded topic and a field it has, an
    array index carries the label it shows, and the panel tree and the panels agree."""
    import json
    import re
    from support.topics import WIRE
    layout = json.loads((REPO / "config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(panels)
    wanted = {"/aircraft/attitude", "/reference/attitude", "/aircraft/body_rates", "/aircraft/air_data",
              "/controller/surfaces", "/controller/estimates", "/controller/diagnostics", "/aircraft/state"}
    seen = set()
    for panel in panels.values():
        assert panel["paths"], panel["title"]
        for path in panel["paths"]:
            m = re.fullmatch(r"(/[\w/]+)\.(vector\.[xyz]|data\[(\d+)\])(\.@degrees)?", path["value"])
            assert m, path["value"]
            topic, index = m.group(1), m.group(3)
            assert topic in TOPICS, topic
            seen.add(topic)
            if index is not None:
                assert TOPICS[topic] == "std_msgs/msg/Float64MultiArray"
                assert WIRE[topic].layout[int(index)] == path["label"], path
            else:
                assert TOPICS[topic] == "geometry_msgs/msg/Vector3Stamped"
    assert wanted <= seen
