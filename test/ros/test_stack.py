"""The node stack against the in-process sampled-data simulator, the recording, the watchdog."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy

from smrac_ros.ros.conversions import LayoutError, labelled_array
from support.topics import STATE_LAYOUT, WIRE
from smrac_ros.ros.lockstep import make_executor, scenario_overrides, spin_until_finished
from smrac_ros.ros.cdr import stamp_reader
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled
from smrac_ros.tools import run_all
from smrac_ros.tools.mcap_run import read_topics, record_from_mcap
from smrac_ros.tools.report import report_recordings
from support.topics import topics_of

REPO = Path(__file__).resolve().parents[2]
SHORT = {"scenario.duration": 3.0}


def _run_in_process(tmp_path, overrides, argv_extra=(), config="paper_disturbed.yaml"):
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / "run"
    code = run_all.main(["--config", str(REPO / "config" / config), "--output", str(out),
                         "--in-process", "--no-report"] + [f"-p{k}:={v}" for k, v in overrides.items()]
                        + list(argv_extra))
    return code, out


def test_in_process_stack_equals_sampled_simulator_and_records_every_topic(tmp_path):
    code, out = _run_in_process(tmp_path, SHORT)
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    sim = run_sampled(sc)
    rec = record_from_mcap(out / "run.mcap", sc)
    assert rec.state.shape == sim.state.shape == (sc.steps + 1, 8)
    np.testing.assert_allclose(rec.x, sim.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.u, sim.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.A_hat, sim.A_hat, rtol=0, atol=1e-9)
    # every topic, one message per step, log time = stamp = k * dt_ns
    topics = read_topics(out / "run.mcap")
    assert set(topics) == set(topics_of(sc).table())
    for topic, msgs in topics.items():
        times = [t for t, _ in msgs]
        assert times == [k * sc.dt_ns for k in range(sc.steps + 1)], topic
    att = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in topics["/aircraft/attitude"]])
    np.testing.assert_array_equal(att, sim.x[:, :3])


def test_stack_flies_through_the_actuators_as_the_sampled_simulator_does(tmp_path):
    """The plant node applies the lag, the rate limits and a transport delay; the controller node
    hedges with the surface positions it reads on /aircraft/state."""
    code, out = _run_in_process(tmp_path, {"scenario.duration": 3.0, "actuators.delay_steps": 3},
                                config="smrac_actuators.yaml")
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    assert sc["controller.hedge"] and sc["actuators.bandwidth_rad_s"] == 20.2
    sim = run_sampled(sc)
    rec = record_from_mcap(out / "run.mcap", sc)
    np.testing.assert_array_equal(rec.x, sim.x)
    np.testing.assert_array_equal(rec.u, sim.u)
    np.testing.assert_array_equal(rec.B_hat, sim.B_hat)
    np.testing.assert_array_equal(rec.applied[:-1], sim.applied[:-1])      # the actuator outputs


def test_a_run_that_loses_control_is_reported_diverged_at_the_simulators_step(tmp_path):
    ov = {"actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": "[80.0, 120.0, 60.0]", "scenario.duration": 4.0}
    code, out = _run_in_process(tmp_path, ov)
    assert code == 0
    report_recordings([out / "run.mcap"], ["run"], out / "report")
    text = (out / "report" / "summary.json").read_text()
    sim = run_sampled(Scenario.from_yaml(out / "scenario.yaml"))
    assert sim.meta["status"] == "diverged"
    m = json.loads(text)["run"]
    assert m["status"] == "diverged" and m["departure_time_s"] == sim.meta["departure_time"]
    assert "NaN" not in text and "Infinity" not in text


def test_recording_opens_in_rosbags_with_ros2_profile(tmp_path):
    code, out = _run_in_process(tmp_path, {"scenario.duration": 0.5})
    assert code == 0
    from mcap.reader import make_reader
    with open(out / "run.mcap", "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert {s.name for s in summary.schemas.values()} == {
        "rosgraph_msgs/msg/Clock", "geometry_msgs/msg/Vector3Stamped", "std_msgs/msg/Float64MultiArray"}
    assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
    assert all(c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata for c in summary.channels.values())
    from rosbags.highlevel import AnyReader
    with AnyReader([out / "run.mcap"]) as bag:
        conns = [c for c in bag.connections if c.topic == "/controller/surfaces"]
        msgs = [bag.deserialize(raw, c.msgtype) for c, t, raw in bag.messages(connections=conns)]
    sc = Scenario.from_yaml(out / "scenario.yaml")
    sim = run_sampled(sc)
    np.testing.assert_array_equal(np.array([[m.vector.x, m.vector.y, m.vector.z] for m in msgs]), sim.u)


def test_two_runs_give_identical_recordings_of_messages(tmp_path):
    """Byte for byte: same messages, stamps and serialized bytes (our codecs zero the padding)."""
    from smrac_ros.tools.mcap_run import iter_raw
    a = sorted(iter_raw(_run_in_process(tmp_path / "a", {"scenario.duration": 0.5})[1] / "run.mcap"))
    b = sorted(iter_raw(_run_in_process(tmp_path / "b", {"scenario.duration": 0.5})[1] / "run.mcap"))
    assert len(a) == 51 * len(topics_of(Scenario.from_yaml(REPO / "config" / "paper_disturbed.yaml")).table())
    assert a == b


def test_watchdog_names_the_missing_peer():
    from smrac_ros.nodes.controller_node import ControllerNode
    from smrac_ros.nodes.plant_node import PlantNode
    sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml", {"ros.watchdog_s": 1.0, "ros.startup_timeout_s": 2.0,
                                                                   **SHORT})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        nodes = [PlantNode(parameter_overrides=scenario_overrides(sc), context=ctx),
                 ControllerNode(parameter_overrides=scenario_overrides(sc), context=ctx)]
        ex = make_executor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        failure = spin_until_finished(ex, nodes)       # no reference_node: nothing may hang
        assert failure is not None and "watchdog" in failure
        assert "reference_node" in failure or "controller_node" in failure
        for n in nodes:
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_malformed_arrays_are_refused_with_a_reason():
    """What a node does on receipt: decode the serialized bytes, refuse with the reason."""
    from rclpy.serialization import serialize_message
    codec = WIRE["/aircraft/state"]
    msg = labelled_array(STATE_LAYOUT, 0, [0.0] * 10)          # one short
    with pytest.raises(LayoutError, match="expected 12 elements"):
        codec.decode(serialize_message(msg))
    msg = labelled_array(STATE_LAYOUT, 0, [0.0] * 10 + [float("nan")])
    with pytest.raises(LayoutError, match="non-finite values in \\['surface_elevator'\\]"):
        codec.decode(serialize_message(msg))
    msg = labelled_array(STATE_LAYOUT[:1] + ("x",) + STATE_LAYOUT[2:], 0, [0.0] * 11)   # same size, other labels
    with pytest.raises(LayoutError, match="not the documented one"):
        codec.decode(serialize_message(msg))
    with pytest.raises(LayoutError, match="t_ns must be a non-negative integer"):
        codec.decode(serialize_message(labelled_array(STATE_LAYOUT, 0.5, [0.0] * 11)))
    with pytest.raises(LayoutError, match="truncated|malformed"):
        codec.decode(serialize_message(labelled_array(STATE_LAYOUT, 0, [0.0] * 11))[:-9])


def test_sim_time_parser_matches_deserialized_stamp():
    from rclpy.serialization import serialize_message
    for t_ns in (0, 10_000_000, 123_456_789_012):
        for layout in (STATE_LAYOUT, ("t_ns",), ("t_ns", "a")):             # label paddings 0..3
            msg = labelled_array(layout, t_ns, range(len(layout) - 1))
            assert stamp_reader("std_msgs/msg/Float64MultiArray")(serialize_message(msg)) == t_ns


def test_run_all_separate_processes_end_to_end(tmp_path):
    out = tmp_path / "procs"
    proc = subprocess.run([sys.executable, "-m", "smrac_ros.tools.run_all", "--config",
                           str(REPO / "config/paper_disturbed.yaml"), "--output", str(out),
                           "-p", "scenario.duration:=1.0"], capture_output=True, text=True, timeout=240, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    for name in ("run.mcap", "summary.json", "metrics.md", "fig1_reference.png", "controls.png"):
        assert (out / name).is_file(), name
    sc = Scenario.from_yaml(out / "scenario.yaml")
    rec = record_from_mcap(out / "run.mcap", sc)
    np.testing.assert_allclose(rec.x, run_sampled(sc).x, rtol=0, atol=1e-9)
    # every process of the run on the stack's Fast DDS profile (run_all's and each node's own report)
    shipped = str((REPO / "config" / "fastdds_lockstep.xml").resolve())
    assert json.loads((out / "run.json").read_text())["dds_profile"] == shipped
    for name in run_all.NODES:
        assert f"Fast DDS profile: {shipped}" in (out / "logs" / f"{name}.log").read_text(), name


def test_run_all_refuses_bad_config_and_output_before_starting(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    controller: {nu: -1.0}\n")
    assert run_all.main(["--config", str(bad), "--output", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    assert run_all.main(["--config", str(REPO / "config/paper_disturbed.yaml"),
                         "--output", str(blocker / "out")]) == 2
    # a named output directory whose parent is missing is a typo, not a request for a new tree
    assert run_all.main(["--config", str(REPO / "config/paper_disturbed.yaml"),
                         "--output", str(tmp_path / "missing" / "out")]) == 2
    assert not (tmp_path / "missing").exists()


def test_the_stack_measures_through_the_sensors_and_records_the_truth_apart(tmp_path):
    """/aircraft/state and the Vector3Stamped topics carry what the sensors measure (noise, bias,
    latency), /aircraft/truth the true state; both equal run_sampled's, and the record is the truth."""
    ov = {"scenario.duration": 2.0, "sensors.noise_rates_dps": 0.5, "sensors.noise_air_data_deg": 0.3,
          "sensors.bias_attitude_deg": "[0.2, -0.1, 0.0]", "sensors.latency_steps": 3, "sensors.seed": 4}
    code, out = _run_in_process(tmp_path, ov, config="paper_disturbed_actuators.yaml")
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    assert sc["sensors.latency_steps"] == 3
    sim = run_sampled(sc)
    rec = record_from_mcap(out / "run.mcap", sc)
    np.testing.assert_array_equal(rec.x, sim.x)
    np.testing.assert_array_equal(rec.measured, sim.measured)
    np.testing.assert_array_equal(rec.u, sim.u)
    assert np.max(np.abs(rec.measured[:, :8] - rec.state)) > np.radians(0.5)
    topics = read_topics(out / "run.mcap")
    rates = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in topics["/aircraft/body_rates"]])
    np.testing.assert_array_equal(rates, sim.measured[:, 3:6])
    truth = np.array([m.data[1:9] for _, m in topics["/aircraft/truth"]])
    np.testing.assert_array_equal(truth, sim.state)


@pytest.mark.parametrize("law", ["indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi"])
def test_the_stack_flies_every_law_as_the_sampled_simulator_does(tmp_path, law):
    code, out = _run_in_process(tmp_path, {"scenario.duration": 2.0, "controller.law": law},
                                config="paper_disturbed_actuators.yaml")
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    sim = run_sampled(sc)
    rec = record_from_mcap(out / "run.mcap", sc)
    np.testing.assert_array_equal(rec.x, sim.x)
    np.testing.assert_array_equal(rec.u, sim.u)
    np.testing.assert_array_equal(rec.diagnostics, sim.diagnostics)
    msg = read_topics(out / "run.mcap")["/controller/diagnostics"][0][1]
    labels = msg.layout.dim[0].label.split(",")
    assert labels == ["t_ns"] + list(build(sc).controller.diagnostic_labels)
    assert len(labels) == (23 if law == "incremental_smrac" else 20)          # d_hat: three more
