"""controller_node changed while running, and learned estimates kept (the controller in your own graph: live changes)."""

import numpy as np
import pytest
import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from smrac_ros.aircraft import model as ac
from smrac_ros.systems.estimates import load_estimates, save_estimates
from smrac_ros.nodes.controller_node import ControllerNode
from smrac_ros.ros.lockstep import make_executor, scenario_overrides
from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled
from smrac_ros.aircraft.report import errors_deg
from support.ros_calls import call_service


@pytest.fixture
def node(tmp_path):
    rclpy.init()
    sc = Scenario.from_yaml("config/paper_disturbed.yaml",
                            {"controller.save_estimates_file": str(tmp_path / "learned.yaml")})
    n = ControllerNode(parameter_overrides=scenario_overrides(sc))
    client = rclpy.create_node("param_client")
    ex = make_executor()
    ex.add_node(n)
    ex.add_node(client)
    yield n, client, ex
    ex.shutdown()
    n.destroy_node()
    client.destroy_node()
    rclpy.try_shutdown()


def _set(ex, client_node, name, value):
    """What ``ros2 param set /controller_node NAME VALUE`` does: the node's set_parameters service."""
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return call_service(ex, client_node, SetParameters, "/controller_node/set_parameters", req).results[0]


def test_param_set_changes_the_law_live_and_a_bad_value_is_refused_keeping_the_old(node):
    n, client, ex = node
    smrac = n.controller.smrac
    assert _set(ex, client, "controller.nu", 0.2).successful and smrac.gains.nu == 0.2
    assert n.get_parameter("controller.nu").value == 0.2
    assert _set(ex, client, "controller.Gamma1_diag", [10.0, 20.0, 30.0]).successful
    np.testing.assert_array_equal(smrac.gains.Gamma1, np.diag([10.0, 20.0, 30.0]))
    assert _set(ex, client, "controller.dead_zone", [0.0, 0.0, 0.0]).successful and not smrac.law.use_dead_zone[0]
    assert _set(ex, client, "controller.adapt", False).successful and not smrac.gains.adapt
    before = (smrac.gains.Gamma2.copy(), smrac.gains.nu)
    refused = [
        ("controller.nu", -1.0, ""),                                   # rclpy's own range check
        ("controller.Gamma2_diag", [1e4, -5.0, 1e4], "controller.Gamma2_diag"),
        ("controller.dead_zone", [0.1, 0.1], "controller.dead_zone: expected 3 numbers"),
        ("controller.lam", 3.0, "read-only"),
    ]
    for name, value, reason in refused:
        result = _set(ex, client, name, value)
        assert not result.successful, name
        assert reason in result.reason, (name, result.reason)
    np.testing.assert_array_equal(smrac.gains.Gamma2, before[0])
    assert smrac.gains.nu == before[1] and n.get_parameter("controller.nu").value == 0.2
    assert list(n.get_parameter("controller.Gamma2_diag").value) == [1e4] * 3


def test_reset_and_save_estimates_services(node, tmp_path):
    n, client, ex = node
    smrac = n.controller.smrac
    nominal = n.controller.nominal
    smrac.A_hat = smrac.A_hat + 0.5
    smrac.B_hat = smrac.B_hat * 1.3
    saved = call_service(ex, client, Trigger, "/controller_node/save_estimates", Trigger.Request())
    assert saved.success and str(tmp_path / "learned.yaml") in saved.message
    A, B = load_estimates(tmp_path / "learned.yaml")
    np.testing.assert_array_equal(A, smrac.A_hat)
    np.testing.assert_array_equal(B, smrac.B_hat)
    reset = call_service(ex, client, Trigger, "/controller_node/reset_estimates", Trigger.Request())
    assert reset.success
    np.testing.assert_array_equal(smrac.A_hat, ac.a_matrix(nominal))
    np.testing.assert_array_equal(smrac.B_hat, ac.b_matrix(nominal))


def test_a_flight_started_from_saved_estimates_tracks_better_than_one_from_the_nominal(tmp_path):
    sc = Scenario.from_yaml("config/paper_ideal.yaml")
    first = run_sampled(sc)
    path = save_estimates(tmp_path / "learned.yaml", first.A_hat[-1], first.B_hat[-1])
    second = run_sampled(Scenario.from_yaml("config/paper_ideal.yaml", {"controller.initial_estimates_file": str(path)}))
    peak_first, peak_second = (np.abs(errors_deg(r)[:, :3]).max() for r in (first, second))
    rms_first, rms_second = (np.sqrt(np.mean(errors_deg(r)[:, :3] ** 2)) for r in (first, second))
    assert peak_second < 0.7 * peak_first and rms_second < rms_first
    np.testing.assert_array_equal(second.A_hat[0], first.A_hat[-1])


def test_a_bad_estimates_file_is_refused_naming_the_key_and_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("A_hat: [[1.0, 2.0]]\nB_hat: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n")
    for path, reason in ((bad, "A_hat must be 3 x 10"), (tmp_path / "missing.yaml", "cannot read")):
        sc = Scenario.from_yaml("config/paper_ideal.yaml", {"controller.initial_estimates_file": str(path)})
        with pytest.raises(ScenarioError, match=f"controller.initial_estimates_file: {path}: {reason}"):
            build(sc)


def test_a_per_axis_value_changed_while_running_takes_the_flown_systems_degrees_of_freedom():
    """A plug-in in the plane (n = 2): Gamma1_diag takes two numbers live, and three are refused by name
    (the check once held every system to three)."""
    sc = Scenario.from_flat({"system.name": "planar", "system.module": "support.pointmass_system:planar",
                             "scenario.duration": 4.0, "scenario.control_rate_hz": 50.0,
                             "controller.Am_diag": [-1.0, -1.0], "controller.lam": 1.0,
                             "controller.Gamma1_diag": [1.0, 1.0], "controller.Gamma2_diag": [0.01, 0.01]})
    rclpy.init()
    try:
        n = ControllerNode(parameter_overrides=scenario_overrides(sc))
        client = rclpy.create_node("param_client")
        ex = make_executor()
        ex.add_node(n)
        ex.add_node(client)
        try:
            assert _set(ex, client, "controller.Gamma1_diag", [10.0, 20.0]).successful
            np.testing.assert_array_equal(n.controller.smrac.gains.Gamma1, np.diag([10.0, 20.0]))
            refused = _set(ex, client, "controller.Gamma1_diag", [1.0, 2.0, 3.0])
            assert not refused.successful and "controller.Gamma1_diag: expected 2 numbers" in refused.reason
            np.testing.assert_array_equal(n.controller.smrac.gains.Gamma1, np.diag([10.0, 20.0]))
        finally:
            ex.shutdown()
            n.destroy_node()
            client.destroy_node()
    finally:
        rclpy.try_shutdown()
