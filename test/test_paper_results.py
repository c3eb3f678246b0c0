"""The paper's three results (Figs. 2-10), reproduced by the in-process simulators."""

import numpy as np
import pytest

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.sim.continuous import run_continuous
from smrac_ros.sim.sampled import run_sampled

from smrac_ros.tools.report import errors_deg

D = np.degrees


def test_reference_maneuver_meets_spec():
    sc = Scenario.from_yaml("config/paper_ideal.yaml")
    rec = run_sampled(sc)
    psi_final = D(rec.ref[-1, 2])
    assert psi_final == pytest.approx(180.0, abs=0.01)
    assert D(rec.ref[:, 0]).max() == pytest.approx(D(np.arccos(1 / 9)), abs=1e-6)
    u_r = rec.ref[:, 9:12]
    P = ac.parameter_set("A")
    assert np.all(u_r >= P.surface_min) and np.all(u_r <= P.surface_max)
    assert np.abs(rec.ref[:, 13]).max() < 1e-12                        # beta_r = 0: rolls about the velocity


def test_exact_parameters_continuous_tracks_to_1e_3_deg_and_sampled_converges_with_rate():
    ov = {"perturbation.fraction": 0.0, "controller.adapt": False}
    sc = Scenario.from_yaml("config/paper_ideal.yaml", ov)
    t = np.linspace(0.0, 20.0, 401)
    sol, o = run_continuous(sc, t_eval=t)
    ref = np.array([np.concatenate([s.sigma_r, s.omega_r]) for s in map(o.maneuver.sample, t)])
    assert np.abs(D(sol.y[:6].T - ref)).max() < 1e-3
    # sampled-data with zero-order hold: first-order in the period
    peaks = []
    for hz in (100.0, 200.0):
        rec = run_sampled(Scenario.from_yaml("config/paper_ideal.yaml", {**ov, "scenario.control_rate_hz": hz}))
        peaks.append(np.abs(errors_deg(rec)[:, :3]).max())
    assert peaks[0] < 0.3
    assert peaks[1] == pytest.approx(peaks[0] / 2, rel=0.1)


def test_paper_ideal_errors_converge():
    e = errors_deg(run_sampled(Scenario.from_yaml("config/paper_ideal.yaml")))
    assert np.abs(e[-1, :3]).max() < 0.25
    assert np.abs(e[-1, 3:6]).max() < 0.1
    assert abs(e[-1, 7]) < 0.5


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_paper_disturbed_and_no_adaptation(seed):
    ov = {"perturbation.seed": seed}
    e_d = errors_deg(run_sampled(Scenario.from_yaml("config/paper_disturbed.yaml", ov)))
    e_n = errors_deg(run_sampled(Scenario.from_yaml("config/paper_no_adaptation.yaml", ov)))
    peak_d = np.abs(e_d[:, :3]).max()
    assert peak_d < 8.0
    assert np.abs(e_d[-1, 3:6]).max() < 0.15           # rate errors near zero at the end
    assert np.abs(e_d[-1, 6:8]).max() < 0.5            # alpha, beta near zero at the end
    assert np.abs(e_n[:, :3]).max() >= 1.5 * peak_d    # without adaptation: clearly worse
