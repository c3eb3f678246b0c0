"""The shipped configuration: the _actuators and F-16 configs fly the incremental SMRAC,
the paper configs the paper's law; its learning switched off is INDI on the known model, step for
step; and on the shipped disturbed case it tracks, learns B and stays in control."""
import math

import numpy as np
import pytest

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario, shipped_config
from smrac_ros.aircraft.batched import run_batched
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled
from smrac_ros.aircraft.report import errors_deg

SHIPPED = ("paper_ideal_actuators", "paper_disturbed_actuators", "paper_no_adaptation_actuators",
           "f16_ideal", "f16_disturbed", "f16_no_adaptation")
PAPER = ("paper_ideal", "paper_disturbed", "paper_no_adaptation",
         "smrac_ideal_actuators", "smrac_actuators", "smrac_no_adaptation_actuators",
         "f16_smrac_ideal", "f16_smrac", "f16_smrac_no_adaptation")
FLIGHT_GRADE = shipped_config("sensors_flight_grade.yaml")


def _config(name):
    return Scenario.from_yaml(shipped_config(f"{name}.yaml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_the_actuators_and_f16_configs_ship_the_incremental_smrac(name):
    sc = _config(name)
    assert sc["controller.law"] == "incremental_smrac"
    assert sc["controller.adapt"] == ("no_adaptation" not in name)
    # the shipped tuning (bench/tune_laws.py's pick), the same in every shipped case
    assert (sc["controller.rls_filter_rad_s"], sc["controller.rls_forgetting"]) == (10.0, 0.999)


@pytest.mark.parametrize("name", PAPER)
def test_the_paper_configs_and_their_actuator_twins_keep_the_papers_law(name):
    assert _config(name)["controller.law"] == "smrac"


def test_each_shipped_case_differs_from_its_disturbed_case_only_where_the_paper_says():
    """ideal: no initial errors, no disturbance, no nu, no dead zone; no_adaptation: adapt off."""
    for plant in ("paper_{}_actuators", "f16_{}"):
        base = _config(plant.format("disturbed")).values
        for case, want in (("ideal", {"initial_errors.attitude_deg", "initial_errors.body_rates_dps",
                                      "initial_errors.air_data_deg", "disturbance.accel_dps2",
                                      "controller.nu", "controller.dead_zone"}),
                           ("no_adaptation", {"controller.adapt"})):
            other = _config(plant.format(case)).values
            differ = {k for k in base if k != "scenario.name" and np.any(np.asarray(base[k]) != np.asarray(other[k]))}
            assert differ == want, (plant, case)


def test_learning_off_is_indi_on_the_known_model_step_for_step():
    """controller.adapt false: no estimator sample, B_hat = B_0 throughout, and the commands of
    controller.law indi on the same case; the batch agrees, with a learning member beside it."""
    over = {"scenario.duration": 3.0, "sensors.seed": 3}
    off = Scenario.from_files([shipped_config("paper_no_adaptation_actuators.yaml"), FLIGHT_GRADE], over)
    indi = Scenario.from_files([shipped_config("paper_no_adaptation_actuators.yaml"), FLIGHT_GRADE],
                               dict(over, **{"controller.law": "indi"}))
    on = Scenario.from_files([shipped_config("paper_disturbed_actuators.yaml"), FLIGHT_GRADE], over)
    a, b = run_sampled(off), run_sampled(indi)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    B_0 = build(off).controller.B_0
    assert np.all(a.B_hat == B_0)
    learned = run_sampled(on)
    assert np.abs(learned.B_hat[-1] - B_0).max() > 1e-3 * np.abs(B_0).max()        # learning does move it
    for sim, bat in zip((a, learned), run_batched([off, on])):
        for key in ("x", "u", "B_hat", "diagnostics"):
            np.testing.assert_allclose(getattr(bat, key), getattr(sim, key), rtol=0, atol=1e-9, err_msg=key)


def test_adapt_can_be_switched_off_while_running_and_b_hat_then_holds():
    """What ``ros2 param set controller.adapt false`` calls: the estimator stops, B_hat holds; a gain
    this law does not have is refused by name."""
    o = build(Scenario.from_files([shipped_config("paper_disturbed_actuators.yaml"), FLIGHT_GRADE],
                                  {"scenario.duration": 2.0}))
    ctrl = o.controller
    with pytest.raises(ValueError, match="incremental_smrac has no adaptation gains to change \\(nu\\)"):
        ctrl.estimates.retune(adapt=False, nu=0.1)
    assert ctrl.estimates.gains.adapt                  # the refused call changed nothing
    ctrl.estimates.retune(adapt=False)
    assert not ctrl.estimates.gains.adapt


def test_the_shipped_disturbed_case_tracks_learns_and_beats_the_papers_hedged_law():
    """The incremental SMRAC's per-member targets on 20 seeds of the shipped case with flight-grade sensors (the
    campaign-sized versions are bench/smrac_targets.py's): in control, peak <= 8 deg, final error
    (last 2 s) <= 0.2 deg, |B_hat - B_true|_F smaller at the end for >= 95 % of the seeds; and the
    final error at least 5x below the paper's hedged law's on every seed."""
    seeds = range(1, 21)
    def members(config):
        return [Scenario.from_files([shipped_config(config), FLIGHT_GRADE],
                                    {"perturbation.seed": s, "sensors.seed": s}) for s in seeds]
    shipped, paper = members("paper_disturbed_actuators.yaml"), members("smrac_actuators.yaml")
    learned = 0
    for sc, rec, old in zip(shipped, run_batched(shipped), run_batched(paper)):
        assert rec.meta["status"] == "ok"
        e, e_old = (np.abs(errors_deg(r)[:, :3]).max(axis=1) for r in (rec, old))
        last = rec.t >= rec.t[-1] - 2.0
        assert e.max() <= 8.0 and e[last].max() <= 0.2, (sc["perturbation.seed"], e.max(), e[last].max())
        assert 5.0 * e[last].max() <= e_old[last].max()
        B_true = ac.b_matrix(build(sc).truth)
        learned += np.linalg.norm(rec.B_hat[-1] - B_true) < np.linalg.norm(rec.B_hat[0] - B_true)
    assert learned >= math.ceil(0.95 * len(seeds))


def test_the_shipped_f16_case_tracks_on_jsbsim():
    """f16_disturbed (the incremental SMRAC on JSBSim's F-16, seed 1): in control, peak <= 8 deg,
    final error (last 2 s) <= 0.2 deg."""
    rec = run_sampled(_config("f16_disturbed"))
    e = np.abs(errors_deg(rec)[:, :3]).max(axis=1)
    assert rec.meta["status"] == "ok"
    assert e.max() <= 8.0 and e[rec.t >= rec.t[-1] - 2.0].max() <= 0.2, (e.max(), e[rec.t >= rec.t[-1] - 2.0].max())
