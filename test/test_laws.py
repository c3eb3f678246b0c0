"""The laws beside SMRAC (controller.law): each one's defining property, and the same interface in every
simulator."""

import math

import numpy as np
import pytest

from smrac_ros.aircraft import system as airframe
from smrac_ros.aircraft import model as ac
from smrac_ros.core.composite import FilteredRls, SecondOrderFilter
from smrac_ros.systems.class_laws import ClassIndi, ClassL1
from smrac_ros.scenario import Scenario, ScenarioError, shipped_config
from smrac_ros.aircraft.batched import run_batched
from smrac_ros.aircraft.build import build
from smrac_ros.aircraft.continuous import run_continuous
from smrac_ros.systems import run_sampled

IDEAL = shipped_config("paper_ideal.yaml")
ACT = shipped_config("smrac_actuators.yaml")


def _model_terms(o, rec):
    """A g + H of the true airplane along the record (what INDI does not model), per step."""
    m, A = ac.structured_model(o.truth), ac.a_matrix(o.truth)
    return np.array([A.dot(m.g(x[0:3], x[3:6], x[6:8])) + m.H(x[0:3], x[3:6], x[6:8]) for x in rec.state])


@pytest.mark.parametrize("bandwidth", [20.0, 40.0, 80.0])
def test_indi_with_exact_b_and_an_instant_actuator_reaches_nu_within_its_filters_lag(bandwidth):
    sc = Scenario.from_yaml(IDEAL, {"controller.law": "indi", "controller.indi_filter_rad_s": bandwidth,
                                    "perturbation.fraction": 0.0})
    o = build(sc)
    assert isinstance(o.controller, ClassIndi)
    np.testing.assert_array_equal(o.controller.B_0[0], ac.b_matrix(o.truth))      # exact B
    rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
    dt = rec.meta["dt"]
    achieved = np.diff(rec.x[:, 3:6], axis=0) / dt                 # omega' over each period
    labels = o.controller.diagnostic_labels
    nu = rec.diagnostics[:-1, labels.index("nu_p"):labels.index("nu_r") + 1]
    # what is left is the change of the unmodelled terms over the filter's lag (2 zeta / omega_n) and a period
    f_rate = np.abs(np.diff(_model_terms(o, rec), axis=0)).max(0) / dt
    lag = 2 * sc["controller.indi_filter_damping"] / bandwidth + dt
    assert np.all(np.abs(achieved - nu).max(0) <= 1.5 * lag * f_rate), (np.abs(achieved - nu).max(0), lag * f_rate)


def test_the_second_order_filter_is_exact_on_a_step():
    f = SecondOrderFilter(40.0, 0.7, 0.01, n=1)
    f.update([0.0])
    outs = [f.update([1.0]) for _ in range(300)]
    out, rate = np.array([o[0][0] for o in outs]), np.array([o[1][0] for o in outs])
    wn, z = 40.0, 0.7
    wd = wn * math.sqrt(1 - z * z)
    t = np.arange(300) * 0.01
    step = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    np.testing.assert_allclose(out, step, atol=1e-12)
    np.testing.assert_allclose(rate, wn / math.sqrt(1 - z * z) * np.exp(-z * wn * t) * np.sin(wd * t), atol=1e-10)
    assert abs(out[-1] - 1.0) < 1e-12 and abs(rate[-1]) < 1e-10


def test_l1s_predictor_error_stays_inside_its_bound_on_the_ideal_case():
    """Piecewise-constant adaptation: omega_tilde(t_k+1) = -int e^(-a(T-tau)) sigma(tau) dtau, so
    |omega_tilde| <= Phi(T) max|sigma|, sigma the part of omega' the predictor does not hold: here
    (exact model, no disturbance) the change of A g + H within a period, a's pull on omega, and the
    surfaces it is driven with (measured at t_k: with an instantaneous actuator, the previous command)
    against those that act over the period."""
    sc = Scenario.from_yaml(IDEAL, {"controller.law": "l1", "perturbation.fraction": 0.0})
    o = build(sc)
    ctrl = o.controller
    assert isinstance(ctrl, ClassL1)
    rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
    dt = rec.meta["dt"]
    labels = ctrl.diagnostic_labels
    tilde = rec.diagnostics[:, labels.index("omega_tilde_p"):labels.index("omega_tilde_r") + 1]
    f = _model_terms(o, rec)
    omega_dot = np.abs(np.diff(rec.x[:, 3:6], axis=0)).max() / dt
    surface_gap = np.abs((rec.applied[1:] - rec.measured[1:, 8:]) @ ctrl.B_0[0].T).max()
    sigma_max = np.abs(np.diff(f, axis=0)).max() + ctrl.a[0] * dt * omega_dot + surface_gap
    assert np.abs(tilde).max() <= 1.05 * ctrl.Phi[0] * sigma_max, (np.abs(tilde).max(), ctrl.Phi[0] * sigma_max)
    # a real uncertainty (the disturbed case) is what sigma_hat then learns: far above that bound
    dist = run_sampled(Scenario.from_yaml(shipped_config("paper_disturbed.yaml"), {"controller.law": "l1"}))
    sig = dist.diagnostics[-200:, labels.index("sigma_hat_p"):labels.index("sigma_hat_r") + 1]
    assert np.abs(sig).mean() > 10 * np.abs(rec.diagnostics[-200:, labels.index("sigma_hat_p")]).mean()


def test_l1s_measured_surface_predictor_needs_a_lagged_actuator_at_high_filter_bandwidth():
    """Found while tuning: at w_c = 160 rad/s the measured-surface predictor (one step behind an
    instantaneous actuator) loses control; the command-driven one, or w_c = 40 (the default), does not.
    With the F-16's lag (the configs that fly 160) it holds."""
    over = {"controller.law": "l1", "controller.l1_bandwidth_rad_s": 160.0, "scenario.duration": 4.0}
    assert run_sampled(Scenario.from_yaml(IDEAL, over)).meta["status"] == "diverged"
    for extra in ({"controller.l1_predictor_input": "command"}, {"controller.l1_bandwidth_rad_s": 40.0}):
        assert run_sampled(Scenario.from_yaml(IDEAL, dict(over, **extra))).meta["status"] == "ok"
    assert run_sampled(Scenario.from_yaml(shipped_config("l1_actuators.yaml"), {"scenario.duration": 4.0})).meta["status"] == "ok"


def test_l1_learns_a_constant_disturbance_that_dynamic_inversion_cannot():
    base = {"perturbation.fraction": 0.0, "disturbance.accel_dps2": [6.0, -6.0, 6.0]}
    final = {}
    for law in ("l1", "dynamic_inversion"):
        rec = run_sampled(Scenario.from_yaml(IDEAL, dict(base, **{"controller.law": law})))
        last = rec.t >= rec.t[-1] - 2.0
        final[law] = np.degrees(np.abs(rec.x[last, :3] - rec.ref[last, :3]).max())
    assert final["l1"] < 0.1 * final["dynamic_inversion"], final


def test_dynamic_inversion_is_smrac_with_adaptation_off_bit_for_bit():
    a = run_sampled(Scenario.from_yaml(ACT, {"controller.law": "dynamic_inversion", "scenario.duration": 3.0}))
    b = run_sampled(Scenario.from_yaml(ACT, {"controller.adapt": False, "scenario.duration": 3.0}))
    for key in ("x", "u", "A_hat", "B_hat", "diagnostics"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


@pytest.mark.parametrize("law", ["indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi"])
def test_every_law_reports_labelled_diagnostics_and_runs_in_every_in_process_simulator(law):
    over = {"controller.law": law, "scenario.duration": 3.0}
    sc = Scenario.from_yaml(ACT, over)
    rec = run_sampled(sc)
    o = build(sc)
    assert rec.diagnostics.shape[1] == len(o.controller.diagnostic_labels) == (22 if law == "incremental_smrac" else 19)
    assert o.controller.diagnostic_labels[:10] == build(Scenario.from_yaml(ACT)).controller.diagnostic_labels
    if law not in ("incremental_smrac", "adaptive_indi", "rls_indi"):
        np.testing.assert_array_equal(rec.A_hat[-1], ac.a_matrix(o.nominal))       # nothing learned
    others = [Scenario.from_yaml(ACT, dict(over, **{"perturbation.seed": 2, "sensors.noise_rates_dps": 0.2,
                                                     "sensors.latency_steps": 2, "sensors.seed": 2})),
              Scenario.from_yaml(ACT, dict(over, **{"perturbation.seed": 3, "controller.alpha_beta_loop": True}))]
    bat = run_batched([sc] + others)
    for b, sim in zip(bat, [rec] + [run_sampled(o) for o in others]):
        assert b.meta["engine"] == "batched"
        for key in ("x", "eta", "u", "applied", "A_hat", "B_hat", "diagnostics", "measured"):
            np.testing.assert_allclose(getattr(b, key), getattr(sim, key), rtol=0, atol=1e-9, err_msg=key)
    with pytest.raises(ScenarioError, match=f"controller.law: {law} is a sampled-data law"):
        run_continuous(Scenario.from_yaml(shipped_config("paper_disturbed.yaml"), over))


def test_indi_without_surface_sensors_uses_its_own_actuator_model():
    over = {"controller.law": "indi", "scenario.duration": 4.0}
    measured = run_sampled(Scenario.from_yaml(ACT, over))
    model = run_sampled(Scenario.from_yaml(ACT, dict(over, **{"controller.indi_surfaces": "model"})))
    # the model is the scenario's own actuator, so without noise it sees what the sensors would
    labels = build(Scenario.from_yaml(ACT, over)).controller.diagnostic_labels
    cols = slice(labels.index("delta_f_aileron"), labels.index("delta_f_elevator") + 1)
    np.testing.assert_allclose(model.diagnostics[5:, cols], measured.diagnostics[5:, cols], atol=1e-9)
    # ... but surface noise reaches only the law that reads the sensors
    noisy = {"sensors.noise_surfaces_deg": 0.5, "sensors.seed": 3}
    a = run_sampled(Scenario.from_yaml(ACT, dict(over, **noisy)))
    b = run_sampled(Scenario.from_yaml(ACT, dict(over, **noisy, **{"controller.indi_surfaces": "model"})))
    np.testing.assert_allclose(b.u, model.u, atol=1e-12)
    assert np.abs(a.u - measured.u).max() > 1e-3
    # vectorised in the batch like every law, with and without surface sensors, noisy or not
    scs = [Scenario.from_yaml(ACT, dict(over, **extra)) for extra in (
        {"controller.indi_surfaces": "model"}, {}, dict(noisy, **{"controller.indi_surfaces": "model"}),
        dict(noisy, **{"controller.indi_surfaces": "model", "actuators.delay_steps": 3}))]
    for bat, sc in zip(run_batched(scs), scs):
        sim = run_sampled(sc)
        assert bat.meta["engine"] == "batched"
        for key in ("x", "u", "diagnostics"):
            np.testing.assert_allclose(getattr(bat, key), getattr(sim, key), rtol=0, atol=1e-9, err_msg=key)


def test_the_filtered_least_squares_recovers_a_known_member_of_the_class():
    """omega' = A g + B u + H + d sampled finely: the fit of the filtered signals finds A, B and d."""
    rng = np.random.default_rng(4)
    A = np.array([[-2.0, 0.5], [0.3, -1.0]])
    B = np.array([[4.0, 0.0], [1.0, 3.0]])
    d = np.array([0.2, -0.1])
    A_0, B_0 = 1.3 * A, 0.7 * B
    dt = 1e-3
    est = FilteredRls(A_0, B_0, A != 0, B != 0, dt, filter_bandwidth=20.0, forgetting=1.0, prior_fraction=1.0)
    omega = np.zeros(2)
    freqs = rng.uniform(0.5, 3.0, (2, 3))
    for k in range(20000):                              # 20 s of two multisine inputs
        t = k * dt
        u = np.sin(freqs * t).sum(1)
        g = np.array([omega[0], omega[1]])
        H = np.array([0.1 * math.sin(omega[1]), 0.0])
        est.update(omega[None], g[None], H[None], u[None])
        f = lambda w: A.dot(w) + B.dot(u) + np.array([0.1 * math.sin(w[1]), 0.0]) + d
        k1 = f(omega); k2 = f(omega + 0.5 * dt * k1); k3 = f(omega + 0.5 * dt * k2); k4 = f(omega + dt * k3)
        omega = omega + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(est.A_hat[0], A, atol=0.02)
    np.testing.assert_allclose(est.B_hat[0], B, atol=0.02)
    np.testing.assert_allclose(est.d_hat[0], d, atol=0.01)
    assert est.B_hat[0, 0, 1] == 0.0                       # outside the structure: never learned


def test_incremental_smrac_learns_the_airplane_and_the_disturbance_it_is_flying():
    """Without sensor noise, the learned model ends 5x or more closer to the true airplane, and d_hat at d."""
    for seed in (1, 2):
        sc = Scenario.from_yaml(ACT, {"controller.law": "incremental_smrac", "perturbation.seed": seed})
        o = build(sc)
        rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
        B_true, A_true = ac.b_matrix(o.truth), ac.a_matrix(o.truth)
        assert np.linalg.norm(rec.B_hat[-1] - B_true) < 0.2 * np.linalg.norm(rec.B_hat[0] - B_true)
        assert np.linalg.norm(rec.A_hat[-1] - A_true) < 0.2 * np.linalg.norm(rec.A_hat[0] - A_true)
        labels = o.controller.diagnostic_labels
        d_hat = rec.diagnostics[-1, labels.index("d_hat_p"):labels.index("d_hat_r") + 1]
        np.testing.assert_allclose(np.degrees(d_hat), sc["disturbance.accel_dps2"], atol=0.5)
