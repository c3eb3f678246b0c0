"""Any system of the class through the node stack: a plug-in living only in the test folder flown by
``run_all`` in separate processes, the spacecraft on Basilisk and on its wheels; each recording equals
the in-process loop (``smrac_ros.systems.run_system``) number for number."""

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from smrac_ros.scenario import Scenario
from smrac_ros.systems import metrics, run_system, system_of
from smrac_ros.tools import report, run_all
from smrac_ros.tools.mcap_run import check_recording, read_topics, recorded_scenario, record_from_mcap

REPO = Path(__file__).resolve().parents[2]
SUPPORT = REPO / "test"
FIELDS = ("t", "x", "eta", "ref", "u", "A_hat", "B_hat", "error")


def _assert_same_run(rec, sim):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(rec, name), getattr(sim, name), err_msg=name)
    # the recording ends at t_N: where the actuators go on the last command (a delayed or rate-limited
    # one still moves) is in no message, so its last row repeats the one before
    np.testing.assert_array_equal(rec.applied[:-1], sim.applied[:-1], err_msg="applied")


def _pointmass_yaml(path):
    # pointmass.error and .wind_n off their defaults: a node that did not declare the plug-in's keys
    # would fly the defaults, and its numbers would differ; the class's actuators, sensors and a fault
    # on it, which the plant node must apply as the loop does
    path.write_text(textwrap.dedent("""\
        /**:
          ros__parameters:
            system: {name: pointmass, module: "support.pointmass_system:pointmass"}
            scenario: {name: pointmass_run, duration: 3.0, control_rate_hz: 50.0, plant_substeps: 2}
            pointmass: {error: 0.2, wind_n: [0.8, -0.4, 0.1]}
            actuators: {delay_steps: 1, rate: [20.0], bandwidth_rad_s: 10.0}
            sensors: {noise_omega: [0.01], bias_sigma: [0.02, 0.0, 0.0], latency_steps: 1, seed: 3}
            faults: {time_s: 1.5, effectiveness: [0.5, 1.0, 1.0]}
            controller: {Am_diag: [-1.0, -1.0, -1.0], lam: 1.0, Gamma1_diag: [1.0, 1.0, 1.0],
                         Gamma2_diag: [0.01, 0.01, 0.01]}
        """))
    return path


@pytest.fixture
def plugin_path(monkeypatch):
    """The test folder on the path of this process and of the node processes run_all starts."""
    monkeypatch.syspath_prepend(str(SUPPORT))
    monkeypatch.setenv("PYTHONPATH", str(SUPPORT))


def test_a_third_system_from_the_test_folder_flies_through_run_all_in_processes(tmp_path, plugin_path):
    """The point mass of test/support: its topics are named and laid out from its labels, the recording
    equals the in-process loop bit for bit, and ``report`` reads it back to the same metrics."""
    config = _pointmass_yaml(tmp_path / "pointmass.yaml")
    out = tmp_path / "run"
    assert run_all.main(["--config", str(config), "--output", str(out)]) == 0
    mcap = out / "run.mcap"
    assert check_recording(mcap) == {
        "/clock": "rosgraph_msgs/msg/Clock", "/pointmass/state": "std_msgs/msg/Float64MultiArray",
        "/pointmass/truth": "std_msgs/msg/Float64MultiArray",
        "/pointmass/attitude": "geometry_msgs/msg/Vector3Stamped",
        "/pointmass/body_rates": "geometry_msgs/msg/Vector3Stamped",
        "/reference/state": "std_msgs/msg/Float64MultiArray", "/reference/attitude": "geometry_msgs/msg/Vector3Stamped",
        "/reference/body_rates": "geometry_msgs/msg/Vector3Stamped",
        "/reference/body_accel": "geometry_msgs/msg/Vector3Stamped",
        "/controller/force": "geometry_msgs/msg/Vector3Stamped",
        "/controller/estimates": "std_msgs/msg/Float64MultiArray",
        "/controller/diagnostics": "std_msgs/msg/Float64MultiArray"}
    topics = read_topics(mcap)
    state = topics["/pointmass/state"][0][1]
    assert state.layout.dim[0].label == "t_ns,x,y,z,v_x,v_y,v_z,applied_F_x,applied_F_y,applied_F_z"
    assert topics["/controller/force"][0][1].header.frame_id == "force"
    sc = Scenario.from_yaml(config)
    sim = run_system(system_of(sc), sc)
    rec = record_from_mcap(mcap, recorded_scenario(mcap))
    _assert_same_run(rec, sim)
    # the state topic is what the sensors measured (noise, bias, latency), the law's input, as in the loop
    seen = np.array([list(m.data)[1:] for _, m in topics["/pointmass/state"]])
    np.testing.assert_array_equal(seen, sim.measured)
    assert np.abs(sim.measured[:, 3:6] - sim.x[:, 3:6]).max() > 1e-3
    position = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in topics["/pointmass/attitude"]])
    np.testing.assert_array_equal(position, sim.measured[:, 0:3])
    # adaptation acts in the stack: B_hat moves off the known model
    assert np.abs(rec.B_hat[-1] - rec.B_hat[0]).max() > 1e-4
    summary = json.loads((out / "summary.json").read_text())["pointmass_run"]
    assert summary == metrics(sim)
    assert report.main([str(mcap), "--output", str(tmp_path / "again")]) == 0
    assert json.loads((tmp_path / "again" / "summary.json").read_text())["pointmass_run"] == summary


@pytest.mark.parametrize("config, overrides", [
    ("spacecraft_disturbed.yaml", {"scenario.duration": 20.0}),             # Basilisk's hub
    # our plant, eta = the wheel speeds, behind the class's actuators, sensors and a stuck wheel axis
    ("spacecraft_disturbed_wheels.yaml", {"scenario.duration": 20.0, "plant.backend": "structured",
                                          "actuators.delay_steps": 1,
                                          "actuators.rate": "[0.05]", "actuators.bandwidth_rad_s": 5.0,
                                          "sensors.noise_eta": "[1.0]", "sensors.latency_steps": 1,
                                          "faults.time_s": 12.0, "faults.stuck": "torque_3"}),
    # the class's INDI in the controller node
    ("spacecraft_disturbed.yaml", {"scenario.duration": 20.0, "plant.backend": "structured", "controller.law": "indi",
                                   "controller.indi_filter_rad_s": 10.0}),
])
def test_the_spacecraft_flies_the_node_stack_as_the_in_process_loop(tmp_path, config, overrides):
    out = tmp_path / "run"
    args = ["--config", str(REPO / "config" / config), "--output", str(out), "--in-process"]
    for key, value in overrides.items():
        args += ["-p", f"{key}:={value}"]
    assert run_all.main(args) == 0
    sc = recorded_scenario(out / "run.mcap")
    sim = run_system(system_of(sc), sc)
    rec = record_from_mcap(out / "run.mcap", sc)
    _assert_same_run(rec, sim)
    assert rec.eta.shape[1] == (3 if "wheels" in config else 0)
    torque = read_topics(out / "run.mcap")["/controller/torque"]
    assert len(torque) == sc.steps + 1
    assert set(json.loads((out / "summary.json").read_text())) == {sc["scenario.name"]}


def test_a_controller_node_re_run_against_a_recording_of_the_plug_in_reproduces_it(tmp_path, plugin_path):
    """``replay --step-on /controller/force`` into a fresh controller_node started from the recorded
    scenario: the node finds the plug-in, declares its keys, and answers with the recorded commands."""
    config = _pointmass_yaml(tmp_path / "pointmass.yaml")
    out = tmp_path / "run"
    assert run_all.main(["--config", str(config), "--output", str(out), "--in-process", "--no-report"]) == 0
    from test_replay_report import rerun_controller       # noqa: E402  (the same folder)
    live = rerun_controller(out, ("/pointmass/*", "/reference/*"), "/controller/force")
    recorded = read_topics(out / "run.mcap")["/controller/force"]
    assert len(live) == len(recorded) == 151
    assert [(m.vector.x, m.vector.y, m.vector.z) for m in live] == \
        [(m.vector.x, m.vector.y, m.vector.z) for _, m in recorded]


def test_the_spacecraft_flies_paced_on_its_plants_clock(tmp_path):
    """--real-time 2, as the aircraft's: the plant runs free at 2x real time, the controller and the reference
    act on their timers on its /clock, and the craft stays in control."""
    import gc
    out = tmp_path / "paced"
    gc.collect()
    gc.disable()          # a collector's stall on this long-lived test process costs paced periods (see the aircraft's)
    try:
        code = run_all.main(["--config", str(REPO / "config/spacecraft_disturbed.yaml"), "--output", str(out),
                             "--in-process", "--real-time", "2", "-p", "scenario.duration:=20.0",
                             "-p", "plant.backend:=structured"])
    finally:
        gc.enable()
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    assert sc["controller.mode"] == sc["reference.mode"] == "timer" and sc["plant.real_time_factor"] == 2.0
    topics = read_topics(out / "run.mcap")
    assert len(topics["/clock"]) == sc.steps + 1
    assert len(topics["/controller/torque"]) >= 0.5 * sc.steps                  # the controller flew it
    system = system_of(sc)
    state = {m.data[0]: np.array(m.data[1:7]) for _, m in topics["/spacecraft/state"]}
    ref = {m.data[0]: np.array(m.data[1:10]) for _, m in topics["/reference/state"]}
    errors = [system.error(state[t], ref[t]) for t in sorted(set(state) & set(ref))]
    assert len(errors) >= 0.5 * sc.steps and max(errors) < sc["scenario.departure_deg"]


def test_a_managed_controller_of_another_system_waits_unconfigured_then_configures_its_own_topics():
    import rclpy
    from smrac_ros.nodes.controller_node import ControllerNode
    from smrac_ros.ros.lockstep import scenario_overrides
    sc = Scenario.from_yaml(REPO / "config/spacecraft_disturbed.yaml", {"controller.managed": True,
                                                                         "plant.backend": "structured"})
    rclpy.init()
    try:
        node = ControllerNode(parameter_overrides=scenario_overrides(sc, use_sim_time=None))
        assert node.controller is None and node.count_publishers("/controller/torque") == 0
        node.trigger_configure()
        assert node.controller is not None and node.count_publishers("/controller/torque") == 1
        node.trigger_activate()
        assert node.active
        node.destroy_node()
    finally:
        rclpy.try_shutdown()