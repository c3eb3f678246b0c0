"""Actuator dynamics and time delay: the paper's law against actuator lag and delay, as it fails, and as the hedged law repairs it.

Every case here is the sampled-data simulator (what the ROS stack reproduces). The F-16's actuator
is a 20.2 rad/s first-order lag with rate limits aileron 80, rudder 120, elevator 60 deg/s.
"""

import json

import numpy as np
import pytest

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.continuous import run_continuous
from smrac_ros.systems import run_sampled
from smrac_ros.aircraft.report import errors_deg, write_records

F16 = {"actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": [80.0, 120.0, 60.0]}


def _peak(config, **overrides):
    """(status, peak attitude error [deg]) of a sampled run."""
    rec = run_sampled(Scenario.from_yaml(f"config/{config}.yaml", overrides))
    return rec.meta["status"], float(np.abs(errors_deg(rec)[:, :3]).max())


# -- the failure (the manual's table) --------------------------------------------------------
@pytest.mark.parametrize("seed, parameter_set", [(1, "A"), (2, "A"), (1, "B")])
def test_paper_law_loses_control_with_the_f16_actuator_and_no_adaptation_does_not(seed, parameter_set):
    ov = {**F16, "perturbation.seed": seed, "aircraft.parameter_set": parameter_set}
    assert _peak("paper_disturbed", **ov)[0] == "diverged"
    status, peak = _peak("paper_no_adaptation", **ov)
    assert status == "ok" and peak < 13.0


def test_a_diverged_run_is_reported_as_diverged_without_nan(tmp_path):
    sc = Scenario.from_yaml("config/paper_disturbed.yaml", F16)
    rec = run_sampled(sc)
    assert rec.meta["status"] == "diverged" and 1.0 < rec.meta["departure_time"] < sc["scenario.duration"]
    assert np.all(np.isfinite(rec.x)) and len(rec.t) < sc.steps + 1
    summary = write_records([rec], ["diverged"], tmp_path)
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    loaded = json.loads(text)["diverged"]
    assert loaded["status"] == "diverged" and loaded["departure_time_s"] == rec.meta["departure_time"]
    assert summary["diverged"]["errors"]["all"]["phi"]["peak"] <= sc["scenario.departure_deg"]
    assert "DIVERGED" in (tmp_path / "metrics.md").read_text()


def test_with_a_40_rad_s_lag_the_paper_law_is_worse_than_no_adaptation():
    ov = {"actuators.bandwidth_rad_s": 40.0, "perturbation.seed": 2}
    _, adaptive = _peak("paper_disturbed", **ov)
    _, baseline = _peak("paper_no_adaptation", **ov)
    assert adaptive > 2.0 * baseline


def test_paper_law_tolerates_a_few_ms_of_pure_delay_and_no_adaptation_over_150():
    # the paper's law: bounded with 10 ms of delay, not with 30 ms (seed 1: margin 20 ms)
    assert _peak("paper_disturbed", **{"actuators.delay_steps": 1})[0] == "ok"
    assert _peak("paper_disturbed", **{"actuators.delay_steps": 3})[0] == "diverged"
    assert _peak("paper_no_adaptation", **{"actuators.delay_steps": 15})[0] == "ok"


# -- the repair: the shipped _actuators configs (pseudo-control hedging) ---------------------
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_hedged_law_keeps_control_within_8_deg_and_beats_no_adaptation(seed):
    status, peak = _peak("smrac_actuators", **{"perturbation.seed": seed})
    assert status == "ok" and peak <= 8.0
    _, baseline = _peak("smrac_no_adaptation_actuators", **{"perturbation.seed": seed})
    assert baseline >= 1.5 * peak


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_hedged_law_has_a_time_delay_margin_of_at_least_125_ms(seed):
    """13 extra control steps (130 ms) on top of the actuator: still in control."""
    sc = Scenario.from_yaml("config/smrac_actuators.yaml", {"perturbation.seed": seed})
    extra = int(np.ceil(0.125 * sc["scenario.control_rate_hz"]))
    assert _peak("smrac_actuators", **{"perturbation.seed": seed, "actuators.delay_steps": extra})[0] == "ok"


def test_hedged_ideal_case_stays_close_through_the_actuator():
    """The reference is designed for an instantaneous actuator, so the lag costs tracking in the
    rolls (about 2.5 deg of roll error); the errors then settle (no integral action: the last
    roll-out's attitude error is still decaying at 20 s)."""
    rec = run_sampled(Scenario.from_yaml("config/smrac_ideal_actuators.yaml"))
    e = errors_deg(rec)
    assert rec.meta["status"] == "ok"
    assert np.abs(e[:, :3]).max() < 3.0
    assert np.abs(e[-1, :3]).max() < 0.5 and np.abs(e[-1, 3:6]).max() < 0.1


@pytest.mark.parametrize("actuator", [{}, {"actuators.bandwidth_rad_s": 0.0, "actuators.delay_steps": 5}],
                         ids=["lag 20.2 rad/s", "delay 50 ms"])
def test_hedge_keeps_lyapunov_nonincreasing_through_the_actuator(actuator):
    """Continuous time, ideal case: V(y~) of Eq. (19) with y~ = y - e_h and the regressor delta
    never increases (the hedged Eq. 20); V(y) of the unhedged law does."""
    V = {}
    # the unhedged law only up to its roll-in: past it the run gets stiff (Gamma2 = 1e4 against the
    # lag) on its way to losing control
    for hedge, duration in ((True, 6.0), (False, 2.0)):
        sc = Scenario.from_yaml("config/smrac_ideal_actuators.yaml",             # the box is per step: off here
                                {**actuator, "scenario.duration": duration, "controller.hedge": hedge,
                                 "controller.box_fraction": 0.0})
        sol, o = run_continuous(sc, t_eval=np.linspace(0.0, duration, int(duration * 100) + 1), rtol=1e-8, atol=1e-10)
        t = sol.t
        assert sol.status_text == "ok"
        smrac = o.controller.smrac
        A, B = ac.a_matrix(o.truth), ac.b_matrix(o.truth)
        values = []
        for i, ti in enumerate(t):
            z = sol.y[:, i]
            smrac.A_hat, smrac.B_hat = z[8:38].reshape(3, 10), z[38:47].reshape(3, 3)
            o.controller.command(z[:6], z[6:8], o.maneuver.design.sample(ti))
            y = smrac.last.y - (z[-3:] if hedge else 0.0)
            values.append(smrac.lyapunov(y, A, B))
        V[hedge] = np.array(values)
    assert np.diff(V[True]).max() <= 1e-9 * V[True][0]
    assert V[True][-1] < V[True][0]
    assert np.diff(V[False]).max() > 1e-6 * V[False][0]


def test_continuous_delay_is_the_sampled_delay():
    """The method-of-steps delay of the continuous simulator against the sampled delay line:
    the no-adaptation loop with 100 ms of delay peaks alike (and far from its undelayed peak)."""
    peaks = {}
    for steps in (0, 10):
        sc = Scenario.from_yaml("config/paper_no_adaptation.yaml",
                                {"scenario.duration": 6.0, "actuators.delay_steps": steps})
        sol, o = run_continuous(sc, t_eval=np.linspace(0.0, 6.0, 601), rtol=1e-8, atol=1e-10)
        ref = np.array([o.maneuver.design.sample(ti).sigma_r for ti in sol.t])
        sampled = np.abs(errors_deg(run_sampled(sc))[:, :3]).max()
        peaks[steps] = (np.degrees(np.abs(sol.y[:3].T - ref)).max(), sampled)
    (c0, s0), (c10, s10) = peaks[0], peaks[10]
    assert abs(c10 - s10) < 0.1 * s10
    assert c10 > c0 + 1.0 and s10 > s0 + 1.0


def test_without_the_actuator_the_hedge_leaves_the_paper_results():
    """The paper's disturbed case with the hedge and an instantaneous actuator: still within 8 deg,
    still 1.5x better than no adaptation (the hedge then sees only the one-step ZOH shortfall)."""
    for seed in (1, 2):
        status, peak = _peak("paper_disturbed", **{"perturbation.seed": seed, "controller.hedge": True})
        _, baseline = _peak("paper_no_adaptation", **{"perturbation.seed": seed})
        assert status == "ok" and peak < 8.0 and baseline >= 1.5 * peak
