"""The paper's three results (Figs. 2-10), reproduced by the in-process simulators."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smrac_ros.aircraft import system as airframe
from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.build import build
from smrac_ros.aircraft.continuous import run_continuous
from smrac_ros.systems import run_sampled
from smrac_ros.aircraft.report import errors_deg

D = np.degrees


def test_reference_maneuver_meets_spec():
    sc = Scenario.from_yaml("config/paper_ideal.yaml")
    o = build(sc)
    rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
    design = np.array([o.maneuver.design.sample(t).state() for t in rec.t])
    # the continuous design: exact bank, exact heading change, rolls about the velocity (beta_r = 0)
    assert D(design[-1, 2]) == pytest.approx(180.0, abs=0.01)
    assert D(design[:, 0]).max() == pytest.approx(D(np.arccos(1 / 9)), abs=1e-6)
    assert np.abs(design[:, 7]).max() < 1e-12
    # the held-input reference the sampled loop tracks: the same maneuver within a fraction of a degree
    held = rec.ref[:, [0, 1, 2, 3, 4, 5, 12, 13]]
    assert D(held[-1, 2]) == pytest.approx(180.0, abs=0.01)
    assert np.abs(D(held - design)).max() < 1.0
    assert np.abs(D(held[:, 7])).max() < 0.1                           # beta_r near zero
    u_r = rec.ref[:, 9:12]
    P = ac.parameter_set("A")
    assert np.all(u_r >= P.surface_min) and np.all(u_r <= P.surface_max)


def test_held_reference_satisfies_eqs_3_4_on_every_period():
    """Between samples the reference is the nominal model under the held u_r (Eqs. 3-4)."""
    sc = Scenario.from_yaml("config/paper_ideal.yaml")
    o = build(sc)
    man, nominal = o.maneuver, o.nominal
    for k in (0, 150, 420, 999):
        t0, t1 = k * 0.01, (k + 1) * 0.01
        r0 = man.sample(t0)
        sol = solve_ivp(lambda t, x: ac.state_derivative(nominal, x, r0.u_r), (t0, t1), r0.state(),
                        method="DOP853", rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(man.sample(t1).state(), sol.y[:, -1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(r0.omega_r_dot, ac.state_derivative(nominal, r0.state(), r0.u_r)[3:6],
                                   rtol=0, atol=1e-12)
    # random access (checkpoints, off-grid) gives what the sequential pass gave
    seq = [man.sample(t).state() for t in (3.0, 3.005, 12.34)]
    np.testing.assert_array_equal(build(sc).maneuver.sample(12.34).state(), seq[2])
    np.testing.assert_array_equal(man.sample(3.005).state(), seq[1])


def test_exact_parameters_track_to_1e_3_deg_continuous_and_sampled():
    ov = {"perturbation.fraction": 0.0, "controller.adapt": False}
    sc = Scenario.from_yaml("config/paper_ideal.yaml", ov)
    t = np.linspace(0.0, 20.0, 401)
    sol, o = run_continuous(sc, t_eval=t)
    ref = np.array([o.maneuver.design.sample(ti).state() for ti in t])
    assert np.abs(D(sol.y[:8].T - ref)).max() < 1e-3
    # sampled-data, 100 Hz, zero-order hold: every error (angles, rates, alpha, beta) below 1e-3 deg
    for extra in ({}, {"controller.alpha_beta_loop": True}):
        e = errors_deg(run_sampled(Scenario.from_yaml("config/paper_ideal.yaml", {**ov, **extra})))
        assert np.abs(e).max() < 1e-3


def test_alpha_beta_loop_speeds_up_the_air_data_errors():
    """A 2-deg alpha/beta error in level flight: without the loop it decays only through the zero
    dynamics (beta: the slow lateral mode); with the loop (k = 2/s) it halves much sooner."""
    ov = {"perturbation.fraction": 0.0, "controller.adapt": False, "initial_errors.air_data_deg": [2.0, 2.0],
          "scenario.duration": 6.0, "maneuver.roll_in_start": 8.0, "maneuver.duration": 30.0,
          "controller.k_alpha": 2.0, "controller.k_beta": 2.0}
    halving = {}
    for loop in (False, True):
        rec = run_sampled(Scenario.from_yaml("config/paper_ideal.yaml", {**ov, "controller.alpha_beta_loop": loop}))
        e = np.abs(errors_deg(rec)[:, 6:8])
        halving[loop] = np.array([rec.t[np.argmax(e[:, i] < 1.0)] for i in (0, 1)])
        assert np.all(e[:, :].max(axis=0) <= 2.0 + 1e-9)            # no overshoot beyond the initial error
    assert np.all(halving[True] < halving[False])
    assert halving[True][1] < halving[False][1] / 3                   # beta: at least 3x sooner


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


def test_design_kinematics_in_blocks_equal_single_samples():
    o = build(Scenario.from_yaml("config/paper_ideal.yaml"))
    t = np.array([0.0, 0.5, 1.0, 2.345, 3.0, 7.7, o.maneuver.roll_out_start, 19.99, 20.0, 25.0])
    sig, om, om_dot = o.maneuver.design.kinematics(t)
    for j, tj in enumerate(t):
        s = o.maneuver.design.sample(tj)
        np.testing.assert_allclose(np.concatenate([sig[j], om[j], om_dot[j]]),
                                   np.concatenate([s.sigma_r, s.omega_r, s.omega_r_dot]), rtol=0, atol=1e-14)
