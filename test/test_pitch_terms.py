"""The optional extra pitch terms of the regressor (controller.pitch_terms), on the structured plant."""

import math

import numpy as np
import pytest

from smrac_ros.aircraft import model as ac
from smrac_ros.systems.estimates import EstimatesFileError, load_estimates, save_estimates
from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.aircraft.build import build, known_and_true
from smrac_ros.aircraft.continuous import run_continuous
from smrac_ros.systems import run_sampled

IDEAL = "config/paper_ideal.yaml"


def test_a_constant_pitch_disturbance_is_in_the_class_with_the_bias_term():
    """A constant q' disturbance d_q is A g with the bias column's coefficient d_q: continuous time, ideal
    case, V of Eq. (19) with that coefficient never increases (Eq. 20). With the paper's regressor the
    same disturbance is outside the class and V grows."""
    d_q = math.radians(6.0)
    V = {}
    for terms in ("bias", "none"):
        sc = Scenario.from_yaml(IDEAL, {"scenario.duration": 4.0, "disturbance.accel_dps2": [0.0, 6.0, 0.0],
                                        "controller.pitch_terms": terms})
        sol, o = run_continuous(sc, t_eval=np.linspace(0.0, 4.0, 401), rtol=1e-9, atol=1e-11)
        assert sol.status_text == "ok"
        smrac = o.controller.smrac
        A, B = ac.a_matrix(o.truth), ac.b_matrix(o.truth)
        if terms == "bias":
            assert A.shape == (3, 11) and A[1, 10] == 0.0
            A[1, 10] = d_q                   # the disturbance, written as the bias term's true coefficient
        nA = A.size
        values = []
        for i, ti in enumerate(sol.t):
            z = sol.y[:, i]
            smrac.A_hat, smrac.B_hat = z[8:8 + nA].reshape(A.shape), z[8 + nA:17 + nA].reshape(3, 3)
            o.controller.command(z[:6], z[6:8], o.maneuver.design.sample(ti))
            values.append(smrac.lyapunov(smrac.last.y, A, B))
        V[terms] = np.array(values)
    assert np.diff(V["bias"]).max() <= 1e-9 * V["bias"][0]
    assert np.diff(V["none"]).max() > 1e-8 * V["none"][0]     # seen: 9e-8 (V is mostly the 30 % parameter error)


def test_the_bias_term_learns_a_constant_pitch_moment_and_removes_the_offset():
    """Sampled loop, the disturbance on q' only, dead zone off: the bias estimate goes to d_q and the
    pitch error to zero; without it the pitch error stays (the other columns are ~0 in level flight)."""
    over = {"disturbance.accel_dps2": [0.0, 6.0, 0.0], "controller.nu": 0.0}
    rec = run_sampled(Scenario.from_yaml(IDEAL, {**over, "controller.pitch_terms": "bias"}))
    plain = run_sampled(Scenario.from_yaml(IDEAL, over))
    assert rec.A_hat.shape[2] == 11
    np.testing.assert_allclose(rec.A_hat[-1][1, 10], math.radians(6.0), rtol=0.05)
    assert not rec.A_hat[:, [0, 2], 10].any()                 # the mask: the pitch row only
    theta_end = lambda r: abs(math.degrees(r.x[-1, 1] - r.ref[-1, 1]))   # noqa: E731
    assert theta_end(rec) < 0.1 * theta_end(plain)


def test_zero_coefficient_terms_change_nothing_without_adaptation_and_not_the_draws():
    """The structured plant has no such terms (coefficient 0): with adaptation off the run equals the
    paper regressor's; the paper's perturbed derivatives are drawn as before."""
    base = {"controller.adapt": False, "initial_errors.attitude_deg": [2.0, 2.0, 2.0], "scenario.duration": 5.0}
    a = run_sampled(Scenario.from_yaml(IDEAL, base))
    b = run_sampled(Scenario.from_yaml(IDEAL, {**base, "controller.pitch_terms": "bias_hinges"}))
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
    for i in (0, 1):
        pa = known_and_true(Scenario.from_yaml(IDEAL))[i].derivatives
        pb = known_and_true(Scenario.from_yaml(IDEAL, {"controller.pitch_terms": "bias_hinges"}))[i].derivatives
        assert {k: pb[k] for k in pa} == pa
        assert pb["m_bias"] == pb["m_hinge_5"] == 0.0


def test_the_box_gives_a_zero_nominal_term_the_configured_half_width():
    """box_fraction would close a zero nominal's box; the extra terms get +-pitch_terms_max instead (a hinge:
    over 10 deg), and the bias estimate stops there."""
    sc = Scenario.from_yaml(IDEAL, {"controller.pitch_terms": "bias_hinges", "controller.box_fraction": 0.5,
                                    "controller.pitch_terms_max_dps2": 3.0,
                                    "disturbance.accel_dps2": [0.0, 6.0, 0.0], "scenario.duration": 8.0})
    o = build(sc)
    (lo, hi), _ = o.controller.smrac.box
    assert hi[1, 10] == pytest.approx(math.radians(3.0)) and lo[1, 10] == pytest.approx(-math.radians(3.0))
    assert hi[1, 12] == pytest.approx(math.radians(3.0) / math.radians(10.0))
    rec = run_sampled(sc)
    assert rec.A_hat[:, 1, 10].max() == pytest.approx(math.radians(3.0))      # 6 deg/s^2 wanted, 3 allowed


def test_bad_pitch_term_input_names_the_key(tmp_path):
    with pytest.raises(ScenarioError, match="controller.pitch_terms: must be one of"):
        Scenario.from_flat({"controller.pitch_terms": "quadratic"})
    with pytest.raises(ScenarioError, match="controller.pitch_hinges_deg: .* distinct breakpoints"):
        Scenario.from_flat({"controller.pitch_terms": "hinges", "controller.pitch_hinges_deg": [5.0, 5.0]})
    with pytest.raises(ScenarioError, match="controller.pitch_hinges_deg: .* distinct breakpoints"):
        Scenario.from_flat({"controller.pitch_terms": "bias_hinges", "controller.pitch_hinges_deg": []})
    # an estimates file saved with the paper's regressor does not fit a controller with extra columns
    path = save_estimates(tmp_path / "est.yaml", ac.a_matrix(ac.parameter_set("A")), ac.b_matrix(ac.parameter_set("A")))
    with pytest.raises(EstimatesFileError, match="A_hat must be 3 x 11"):
        load_estimates(path, 11)
    with pytest.raises(ScenarioError, match="controller.initial_estimates_file: .*A_hat must be 3 x 11"):
        build(Scenario.from_yaml(IDEAL, {"controller.pitch_terms": "bias", "controller.initial_estimates_file": str(path)}))


def test_the_batch_runs_pitch_term_members_each_airframe_on_its_own_under_the_batched_law():
    from smrac_ros.aircraft.batched import run_batched
    members = [Scenario.from_yaml(IDEAL, {"controller.pitch_terms": terms, "scenario.duration": 1.0, "perturbation.seed": s})
               for s, terms in ((1, "bias"), (2, "bias_hinges"))]
    for res, sc in zip(run_batched(members), members):
        assert res.meta["engine"] == "batched"
        want = run_sampled(sc)
        assert res.A_hat.shape == want.A_hat.shape
        for key in ("x", "u", "A_hat", "B_hat"):
            np.testing.assert_allclose(getattr(res, key), getattr(want, key), rtol=1e-9, atol=1e-9, err_msg=key)
