"""The shipped spacecraft cases: what each config changes, and the spacecraft's per-member targets on one
member each (the comparison over more members is bench/spacecraft_compare.py's, quoted in the manual):
on Basilisk's hub the disturbed case stays in control, ends within 0.05 deg, and tracks at least 3x
closer than Basilisk's own mrpFeedback with its integral term at the same peak torque; with wheels,
inside their torque and speed limits."""
import numpy as np
import pytest

from smrac_ros.scenario import Scenario, shipped_config
from smrac_ros.spacecraft.simulate import RPM, build, metrics, run

CASES = ("spacecraft_ideal", "spacecraft_disturbed", "spacecraft_no_adaptation")


def _values(name):
    return Scenario.from_yaml(shipped_config(f"{name}.yaml")).values


@pytest.mark.parametrize("wheels", ["", "_wheels"])
def test_each_case_differs_from_the_disturbed_one_only_where_it_says(wheels):
    base = _values(f"spacecraft_disturbed{wheels}")
    want = {"spacecraft_ideal": {"initial_errors.attitude_deg", "initial_errors.body_rates_dps", "spacecraft.disturbance_nm"},
            "spacecraft_no_adaptation": {"controller.adapt"}}
    for case, keys in want.items():
        other = _values(case + wheels)
        differ = {k for k in base if k != "scenario.name" and np.any(np.asarray(base[k]) != np.asarray(other[k]))}
        assert differ == keys, case + wheels


@pytest.mark.parametrize("wheels", ["", "_wheels"])
def test_the_tuned_baselines_fly_the_disturbed_case_and_change_only_their_own_gains(wheels):
    base = _values(f"spacecraft_disturbed{wheels}")
    for name, law in (("spacecraft_mrp_feedback", "mrp_feedback"), ("spacecraft_mrp_steering", "mrp_steering")):
        other = _values(name + wheels)
        assert other["controller.law"] == law
        differ = {k for k in base if k != "scenario.name" and np.any(np.asarray(base[k]) != np.asarray(other[k]))}
        assert all(k == "controller.law" or k.startswith(("controller.mrp_", "controller.servo_")) for k in differ), differ


def test_on_basilisk_smrac_ends_within_005_deg_and_tracks_3x_closer_than_tuned_mrp_feedback():
    over = {"perturbation.seed": 2}
    ours = metrics(run(Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), over)))
    theirs = metrics(run(Scenario.from_yaml(shipped_config("spacecraft_mrp_feedback.yaml"), over)))
    assert ours["status"] == theirs["status"] == "ok"
    assert ours["final_error_deg"] <= 0.05
    assert ours["peak_torque_nm"] == pytest.approx(theirs["peak_torque_nm"], rel=0.01)     # both at the torquer's limit
    assert 3.0 * ours["track_rms_deg"] <= theirs["track_rms_deg"], (ours, theirs)


def test_on_basilisks_wheels_the_law_stays_inside_their_limits_and_tracks_3x_closer_than_tuned_mrp_feedback():
    """Seed 2 on Basilisk's wheels: SMRAC within the wheels' torque and speed limits, within 0.05 deg at
    the end, and 3x closer over the tracking phase than the wheel-aware mrpFeedback tuned for the
    wheels, both at the wheels' torque limit."""
    over = {"perturbation.seed": 2}
    sc = Scenario.from_yaml(shipped_config("spacecraft_disturbed_wheels.yaml"), over)
    rec = run(sc)
    m = metrics(rec)
    theirs = metrics(run(Scenario.from_yaml(shipped_config("spacecraft_mrp_feedback_wheels.yaml"), over)))
    wheels = build(sc).truth.wheels
    assert sc["plant.backend"] == "basilisk"
    assert m["status"] == theirs["status"] == "ok" and m["final_error_deg"] <= 0.05, m
    assert np.abs(rec.applied).max() <= wheels.torque_max + 1e-12
    assert np.abs(rec.eta).max() < sc["spacecraft.wheel_speed_max_rpm"] * RPM
    assert m["peak_torque_nm"] == pytest.approx(theirs["peak_torque_nm"], rel=0.01)
    assert 3.0 * m["track_rms_deg"] <= theirs["track_rms_deg"], (m, theirs)


# campaign_spacecraft.yaml's member 17: an inertia 27 % above the known one about axis 1 and the disturbance
# turned so that the slew asks 1.26 N m of the 1 N m torquer for a minute
INFEASIBLE_SLEW = {"perturbation.seed": 1277003694, "scenario.duration": 300.0, "plant.backend": "structured",
                   "initial_errors.attitude_deg": [-7.840071477633832, 1.1952914772200707, 3.4009876807476225],
                   "initial_errors.body_rates_dps": [0.0713523568041371, 0.10641217880279513, -0.004584441035980769],
                   "spacecraft.disturbance_nm": [0.2379861722363103, 0.24258057481626813, 0.13970413933065187]}


def test_where_the_slew_asks_more_than_the_torquer_the_b_projection_keeps_control():
    """Between the saturated stretches the error the torquer could not remove drives B_hat towards
    zero (an ever heavier craft in the law's eyes) and unboxed SMRAC loses control; kept within
    +-50 % of the inverse inertia's scale (the shipped controller.box_fraction) it keeps control and
    ends within 0.05 deg. Where nothing saturates for long the box never binds (the shipped case is
    unchanged by it: the equality below)."""
    config = shipped_config("spacecraft_disturbed.yaml")
    boxed = metrics(run(Scenario.from_yaml(config, INFEASIBLE_SLEW)))
    unboxed = run(Scenario.from_yaml(config, dict(INFEASIBLE_SLEW, **{"controller.box_fraction": 0.0})))
    assert unboxed.meta["status"] == "diverged"
    assert boxed["status"] == "ok" and boxed["final_error_deg"] <= 0.05, boxed
    short = {"plant.backend": "structured", "scenario.duration": 150.0}
    a = run(Scenario.from_yaml(config, short))
    b = run(Scenario.from_yaml(config, dict(short, **{"controller.box_fraction": 0.0})))
    np.testing.assert_array_equal(a.u, b.u)
