"""A system is a plug-in: a third member of the class that lives only in the test folder
(``support.pointmass_system``) is named in a scenario and flown by ``simulate`` with no change to
the package; its keys are validated like ours; a bad plug-in is named in one line."""
import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.systems import SystemPluginError, load_module_system, run_sampled, run_system, system_of
from smrac_ros.tools import simulate

PLUGIN = {"system.name": "pointmass", "system.module": "support.pointmass_system:pointmass",
          "scenario.duration": 40.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
          "controller.Am_diag": [-1.0] * 3, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 3,
          "controller.Gamma2_diag": [0.01] * 3}


def _yaml(path, name, adapt):
    path.write_text(textwrap.dedent(f"""\
        /**:
          ros__parameters:
            system: {{name: pointmass, module: "support.pointmass_system:pointmass"}}
            scenario: {{name: {name}, duration: 40.0, control_rate_hz: 50.0, plant_substeps: 2}}
            pointmass: {{error: 0.3, wind_n: [0.5, -0.3, 0.0]}}
            controller: {{Am_diag: [-1.0, -1.0, -1.0], lam: 1.0, Gamma1_diag: [1.0, 1.0, 1.0],
                          Gamma2_diag: [0.01, 0.01, 0.01], adapt: {str(adapt).lower()}}}
        """))
    return str(path)


def test_a_system_of_the_test_folder_flies_through_simulate_and_adaptation_removes_its_offset(tmp_path, capsys):
    """30 % wrong mass and drag and a constant wind: the known-model inversion keeps an offset from
    the circle (0.34 m), SMRAC on the same plug-in (A's constant column learns the wind) ends 5x closer."""
    configs = [_yaml(tmp_path / "a.yaml", "adaptive", True), _yaml(tmp_path / "b.yaml", "fixed", False)]
    assert simulate.main(["--config", configs[0], "--config", configs[1], "--output", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["adaptive"]["status"] == summary["fixed"]["status"] == "ok"
    assert summary["fixed"]["final_error"] > 0.1
    assert summary["adaptive"]["final_error"] < summary["fixed"]["final_error"] / 5, summary
    assert (tmp_path / "out" / "error.png").stat().st_size > 0
    assert "peak force [N]" in capsys.readouterr().out


def test_with_exact_parameters_the_plugins_error_follows_the_reference_model():
    """pointmass.error 0, no wind: y = e' + lambda e decays as e^(A_m t) y(0) (J = I: e = p - p_r),
    up to the 50-Hz sampling."""
    sc = Scenario.from_flat(dict(PLUGIN, **{"pointmass.error": 0.0, "pointmass.wind_n": [0.0, 0.0, 0.0],
                                            "controller.adapt": False, "scenario.duration": 5.0}))
    rec = run_system(system_of(sc), sc)
    y = (rec.x[:, 3:6] - rec.ref[:, 3:6]) + 1.0 * (rec.x[:, 0:3] - rec.ref[:, 0:3])
    want = y[0][None, :] * np.exp(-rec.t)[:, None]
    assert np.abs(y - want).max() < 2e-2 * np.abs(y[0]).max()


def test_each_system_has_its_own_keys_and_another_systems_default_written_back_passes():
    """A scenario carries the class's keys and its own system's, no other's: a recording written when every
    system's keys were in every scenario still reads (another system's key at its default is dropped), and
    such a key set to anything else is refused naming the system that does not read it."""
    from smrac_ros.scenario import SCHEMA, own_fields
    aircraft, spacecraft = (Scenario.from_flat({"system.name": n}) for n in ("aircraft", "spacecraft"))
    assert "maneuver.load_factor" in aircraft.values and "maneuver.load_factor" not in spacecraft.values
    assert "spacecraft.inertia" in spacecraft.values and "spacecraft.inertia" not in aircraft.values
    assert set(spacecraft.values) == {f.key for f in SCHEMA} | {f.key for f in own_fields(spacecraft.values)}
    # the same key, each system's own meaning: the spacecraft's attitude error is a rotation vector
    assert own_fields(spacecraft.values) != own_fields(aircraft.values)
    old = dict(spacecraft.values, **{k: v for k, v in aircraft.values.items() if k not in spacecraft.values})
    assert Scenario.from_flat(old).values == spacecraft.values
    with pytest.raises(ScenarioError, match=r"^maneuver.load_factor: system spacecraft does not read this key, so 5.0"):
        Scenario.from_flat(dict(old, **{"maneuver.load_factor": 5.0}))
    # what a system writes back is what it takes: its exported scenario reads again, key for key
    assert Scenario.from_yaml_text(spacecraft.to_ros_yaml()).values == spacecraft.values


def test_a_plugins_keys_are_checked_by_name_and_unknown_keys_refused():
    with pytest.raises(ScenarioError, match=r"pointmass.error: 1.5 is outside \[0.0, 0.9\]"):
        Scenario.from_flat(dict(PLUGIN, **{"pointmass.error": 1.5}))
    with pytest.raises(ScenarioError, match="pointmass.mass: unknown scenario key"):
        Scenario.from_flat(dict(PLUGIN, **{"pointmass.mass": 2.0}))
    with pytest.raises(ScenarioError, match="system.name: 'rover', but system.module .* is the system 'pointmass'"):
        Scenario.from_flat(dict(PLUGIN, **{"system.name": "rover"}))
    with pytest.raises(ScenarioError, match="system.name: 'rover' is none of aircraft, spacecraft"):
        Scenario.from_flat({"system.name": "rover"})


@pytest.mark.parametrize("spec, message", [
    ("support.pointmass_system", "expected 'package.module:factory'"),
    ("support.no_such_module:f", "cannot import 'support.no_such_module'"),
    ("support.pointmass_system:nothing", "has no callable 'nothing'"),
    ("support.pointmass_system:_model", "returned StructuredModel, not a smrac_ros.systems.System"),
    ("support.pointmass_system:Circle", r"Circle\(\) failed: TypeError"),
])
def test_a_bad_plugin_is_named_in_one_line(spec, message):
    with pytest.raises(SystemPluginError, match=message):
        load_module_system(spec)


def test_a_systems_own_key_may_not_be_one_of_the_class():
    with pytest.raises(ScenarioError, match=r"^system.name: system controller's own key 'controller.nu' is one of "
                                            r"the class's"):
        Scenario.from_flat({"system.name": "controller", "system.module": "support.pointmass_system:takes_a_class_key"})


def test_a_plugin_whose_build_fails_is_named_in_one_line_by_every_tool(tmp_path, capsys):
    config = tmp_path / "broken.yaml"
    config.write_text(Path(_yaml(tmp_path / "a.yaml", "broken", True)).read_text().replace(
        "support.pointmass_system:pointmass", "support.pointmass_system:broken"))
    want = "system pointmass (support.pointmass_system:broken): build failed: ZeroDivisionError: division by zero"
    assert simulate.main(["--config", str(config), "--output", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert want in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    from smrac_ros.tools import campaign, run_all
    assert run_all.main(["--config", str(config), "--output", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert want in err and "Traceback" not in err
    spec = tmp_path / "campaign.yaml"
    spec.write_text(f"campaign: {{name: broken, base: {config}, runs: 2}}\ndispersions: {{}}\n"
                    "criteria:\n  - {metric: departed, max: 0}\n")
    assert campaign.main(["--config", str(spec), "--workers", "0", "--no-progress", "--output", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert want in err and "Traceback" not in err


def test_the_shipped_systems_are_unchanged_by_the_plugin_keys():
    """No system.* keys: the aircraft, as every shipped aircraft config flies it."""
    sc = Scenario.from_flat({})
    assert sc["system.name"] == "aircraft" and sc["system.module"] == ""
    assert system_of(Scenario.from_flat({"system.name": "spacecraft"})).name == "spacecraft"


SPACECRAFT = {"system.name": "spacecraft"}
# the aircraft's own names of the class's hardware, and its keys of air data: each set to something that
# would change an aircraft's run, refused for the others by name, never accepted and ignored (they take
# the class's names: test_class_hardware)
NOT_READ_BY_THE_OTHERS = {
    "actuators.rate_dps": [60.0, 60.0, 60.0], "actuators.min_deg": [-10.0, -10.0, -10.0],
    "sensors.noise_rates_dps": 0.1, "sensors.bias_rates_dps": [0.1, 0.0, 0.0], "faults.derivatives_fraction": 0.3,
    "disturbance.accel_dps2": [6.0, 6.0, 6.0], "initial_errors.air_data_deg": [1.0, 0.0]}


@pytest.mark.parametrize("base", [SPACECRAFT, PLUGIN], ids=["spacecraft", "plug-in"])
@pytest.mark.parametrize("key", sorted(NOT_READ_BY_THE_OTHERS))
def test_a_key_the_system_does_not_read_is_refused_naming_key_and_system(base, key):
    name = base["system.name"]
    with pytest.raises(ScenarioError, match=rf"^{key}: system {name} does not read this key"):
        Scenario.from_flat(dict(base, **{key: NOT_READ_BY_THE_OTHERS[key]}))


def test_a_plugin_starts_from_the_estimates_a_former_flight_saved(tmp_path):
    """controller.initial_estimates_file is the class's: a flight starts where ~/save_estimates left the
    former one, and a file of the wrong shape is named in one line."""
    from smrac_ros.systems.estimates import save_estimates
    first = run_sampled(Scenario.from_flat(PLUGIN))
    saved = save_estimates(tmp_path / "estimates.yaml", first.A_hat[-1], first.B_hat[-1])
    second = run_sampled(Scenario.from_flat(dict(PLUGIN, **{"controller.initial_estimates_file": str(saved)})))
    np.testing.assert_array_equal(second.A_hat[0], first.A_hat[-1])
    np.testing.assert_array_equal(second.B_hat[0], first.B_hat[-1])
    save_estimates(tmp_path / "small.yaml", first.A_hat[-1][:, :2], first.B_hat[-1])
    with pytest.raises(ScenarioError, match=r"^controller.initial_estimates_file: .*small.yaml: A_hat must be 3 x 7"):
        run_sampled(Scenario.from_flat(dict(PLUGIN, **{"controller.initial_estimates_file": str(tmp_path / "small.yaml")})))


def test_what_each_system_reads_passes_and_so_do_defaults_written_back():
    """Its own keys and the class's it applies pass; a scenario written out whole (every key, at its
    default where unset: a recording's, the nodes' parameters file) reads back; the aircraft refuses the
    spacecraft's keys the same way."""
    for flat in (dict(SPACECRAFT, **{"perturbation.fraction": 0.2, "controller.nu": 0.1, "spacecraft.wheels": True}),
                 dict(PLUGIN, **{"pointmass.error": 0.2, "controller.adapt": False})):
        sc = Scenario.from_flat(flat)
        assert Scenario.from_yaml_text(sc.to_ros_yaml()).values == sc.values
    with pytest.raises(ScenarioError, match=r"^controller.nu: system pointmass does not read this key"):
        Scenario.from_flat(dict(PLUGIN, **{"controller.nu": 0.1}))      # its build does not apply it
    with pytest.raises(ScenarioError, match=r"^spacecraft.inertia: system aircraft does not read this key"):
        Scenario.from_flat({"spacecraft.inertia": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]})


def test_run_all_and_campaigns_refuse_an_unread_key_in_one_line(tmp_path, capsys):
    from smrac_ros.tools import campaign, run_all
    cfg = "config/spacecraft_ideal.yaml"
    assert run_all.main(["--config", cfg, "--output", str(tmp_path / "run"), "-p", "sensors.noise_rates_dps:=0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sensors.noise_rates_dps: system spacecraft does not read this key" in err[0]
    assert not (tmp_path / "run").exists()
    camp = tmp_path / "c.yaml"
    camp.write_text(textwrap.dedent("""\
        campaign: {name: c, base: spacecraft_ideal.yaml, runs: 4, overrides: {scenario.duration: 5.0}}
        dispersions:
          faults.derivatives_fraction: {dist: uniform, low: 0.1, high: 0.3}
        criteria:
          - {metric: departed, max: 0}
        """))
    assert campaign.main(["--config", str(camp), "--output", str(tmp_path / "out"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "dispersions.faults.derivatives_fraction: system spacecraft does not read this key" in err
    camp.write_text(camp.read_text().replace("faults.derivatives_fraction: {dist: uniform, low: 0.1, high: 0.3}",
                                             "perturbation.seed: {dist: seed}"))
    assert campaign.main(["--config", str(camp), "--output", str(tmp_path / "out2"), "--workers", "0",
                          "--resilience", "sensors.noise_rates_dps=0,0.1"]) == 2
    assert "--resilience sensors.noise_rates_dps: system spacecraft does not read this key" in capsys.readouterr().err


def test_the_per_axis_gains_take_the_systems_degrees_of_freedom():
    """controller.Am_diag and the Gammas have one entry per degree of freedom: three for the shipped
    systems and this plug-in, refused by name otherwise."""
    with pytest.raises(ScenarioError, match=r"controller.Am_diag: expected 3 numbers \(one per degree of freedom "
                                            r"of system pointmass\), got 2"):
        Scenario.from_flat(dict(PLUGIN, **{"controller.Am_diag": [-1.0, -1.0]}))
    with pytest.raises(ScenarioError, match=r"controller.Gamma2_diag: expected 3 numbers .* system aircraft"):
        Scenario.from_flat({"controller.Gamma2_diag": [1.0] * 4})
    # a value changed while running (controller_node's parameter callback) is held to the flown system's count
    from smrac_ros.scenario import check_value
    assert check_value("controller.Gamma1_diag", [1.0, 2.0], 2) == [1.0, 2.0]
    with pytest.raises(ScenarioError, match=r"controller.Gamma1_diag: expected 2 numbers"):
        check_value("controller.Gamma1_diag", [1.0, 2.0, 3.0], 2)


def test_run_sampled_and_a_campaigns_members_take_any_system():
    """run_sampled and a campaign's members hand any system to the one loop: the same record as run_system,
    the row its own metrics."""
    from smrac_ros.campaign.metrics import system_row
    from smrac_ros.campaign.runner import member_results
    from smrac_ros.systems import run_sampled
    sc = Scenario.from_flat(dict(PLUGIN, **{"scenario.duration": 2.0}))
    direct = run_system(system_of(sc), sc)
    via_sampled = run_sampled(sc)
    np.testing.assert_array_equal(via_sampled.u, direct.u)
    np.testing.assert_array_equal(via_sampled.B_hat, direct.B_hat)
    # batched (the class's batch engine) or one at a time, each member's row is the loop's own
    row = system_row(system_of(sc), direct)
    for engine in ("batched", "sampled"):
        members = member_results([sc, sc], engine)
        for m in members:
            assert m["row"].keys() == row.keys()
            np.testing.assert_allclose([m["row"][k] for k in row], list(row.values()), rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(m["trace"][:, 0], direct.error[::5], rtol=1e-9, atol=1e-12)
    assert [m["row"] for m in member_results([sc], "sampled")] == [row]
