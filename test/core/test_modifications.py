"""Dead zone (Eq. 32), fixed-nu leakage (Eqs. 24-25), the B_hat projection and M = B_hat^-1."""

import numpy as np
import pytest

from smrac_ros.core import SmracController, SmracGains, dead_zone_function
from smrac_ros.core.adaptive import BHatProjection
from support.systems import polar_mass, reference_rates, sampled_loop, scalar_spring


def test_dead_zone_function_is_eq32():
    y0 = np.array([0.1, 0.1, 0.0])
    np.testing.assert_allclose(dead_zone_function(np.array([0.05, -0.3, 0.2]), y0), [0.0, -0.2, 0.2], atol=1e-15)
    np.testing.assert_allclose(dead_zone_function(np.array([0.3, -0.1, -0.2]), y0), [0.2, 0.0, -0.2], atol=1e-15)


def test_no_adaptation_while_y_inside_dead_zone():
    inst = polar_mass()
    y0 = 0.02
    gains = SmracGains(-2.0 * np.eye(2), 1.5, np.eye(2), 50.0, 0.05, dead_zone=y0)
    ctrl = SmracController(inst.model, gains, inst.A_r, inst.B_r)
    h = sampled_loop(inst, ctrl, 8.0, 0.01, sigma_r0=inst.sigma0 + np.array([0.03, 0.02]))
    inside = np.all(np.abs(h["y"][:-1]) <= y0, axis=1)
    changed = np.any(h["A_hat"][1:] != h["A_hat"][:-1], axis=(1, 2)) | np.any(
        h["B_hat"][1:] != h["B_hat"][:-1], axis=(1, 2))
    assert inside.any() and (~inside).any()          # the run visits both regions
    assert not changed[inside].any()                  # frozen exactly inside the zone
    assert changed[~inside].all()                     # adapting outside it
    np.testing.assert_array_equal(np.array(h["dead_zone"]), inside)


def _saturated_spring(**gain_kw):
    """d pushes harder than |u| <= 1 can hold: y stays constant and nonzero, u stays saturated."""
    inst = scalar_spring()
    inst.d = np.array([3.0])
    inst.sigma0 = np.array([0.5])
    gains = SmracGains(-np.eye(1), 1.0, np.eye(1), 2.0, 0.5, **gain_kw)
    return inst, gains


def test_nu_modification_bounds_estimates_where_plain_adaptation_drifts():
    results = {}
    for nu in (0.0, 0.5):
        inst, gains = _saturated_spring(nu=nu)
        ctrl = SmracController(inst.model, gains, inst.A_r, inst.B_r, B_mask=[[False]],
                               u_min=[-1.0], u_max=[1.0])
        h = sampled_loop(inst, ctrl, 60.0, 0.01, sigma_r0=np.array([0.5]))
        assert np.all(np.abs(h["u"][1000:]) == 1.0)                # saturated after 10 s
        norms = np.linalg.norm(h["A_hat"], axis=(1, 2))
        results[nu] = norms
    plain, leaky = results[0.0], results[0.5]
    n = plain.size
    # plain: grows linearly without bound; nu: settles (no growth over the second half)
    assert plain[-1] - plain[n // 2] > 0.4 * (plain[n // 2] - plain[0]) > 1.0
    assert abs(leaky[-1] - leaky[n // 2]) < 1e-3 * leaky[-1]
    assert leaky.max() < 0.5 * plain[-1]


def test_projection_keeps_B_hat_invertible_where_it_is_driven_singular():
    floor = 0.2
    crossed = {}
    for b_floor in (None, floor):
        inst, gains = _saturated_spring(b_floor=b_floor)
        ctrl = SmracController(inst.model, gains, inst.A_r, inst.B_r, u_min=[-1.0], u_max=[1.0])
        h = sampled_loop(inst, ctrl, 30.0, 0.01, sigma_r0=np.array([0.5]))
        crossed[b_floor] = h
    B0 = crossed[None]["B_hat"][0, 0, 0]
    assert crossed[None]["B_hat"][:, 0, 0].min() < 0.0           # unprojected: through singular
    projected = crossed[floor]["B_hat"][:, 0, 0]
    assert projected.min() >= floor * B0 - 1e-12                 # sigma_min(B_hat) >= eps sigma_min(B0)
    assert np.any(crossed[floor]["projection"])


def test_projection_rate_never_increases_lyapunov_for_plants_in_the_set():
    """Tr(B~^T Gamma2^-1 (dB_proj - dB)) <= 0 whenever the true B satisfies the set's condition."""
    rng = np.random.default_rng(7)
    B0 = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    Gamma2 = np.diag([2.0, 0.5, 1.0])
    floor = 0.3
    proj = BHatProjection(B0, floor, Gamma2)
    hits = 0
    for _ in range(300):
        # a point on the boundary: B_hat = B0 (S + K) with lambda_min(S) = floor, K skew
        Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        S = Q @ np.diag([floor, floor + rng.uniform(0, 1), floor + rng.uniform(0, 2)]) @ Q.T
        K = rng.standard_normal((3, 3))
        B_hat = B0 @ (S + 0.5 * (K - K.T))
        dB = rng.standard_normal((3, 3))
        dB_p, acted = proj.project_rate(B_hat, dB)
        c, N = proj.margin(B_hat)
        assert c == pytest.approx(floor, abs=1e-9)
        assert np.sum(N * dB_p) >= -1e-9                      # c does not decrease
        # a true B inside the set
        Q2, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        S2 = Q2 @ np.diag(floor + rng.uniform(0, 2, 3)) @ Q2.T
        K2 = rng.standard_normal((3, 3))
        B_true = B0 @ (S2 + 0.5 * (K2 - K2.T))
        delta = np.trace((B_hat - B_true).T @ np.linalg.solve(Gamma2, dB_p - dB))
        assert delta <= 1e-9
        hits += acted
    assert hits > 50


def test_inverse_propagation_tracks_B_hat_inverse():
    inst = polar_mass()
    gains = SmracGains(-2.0 * np.eye(2), 1.5, np.eye(2), 50.0, 0.5, propagate_inverse=True)
    ctrl = SmracController(inst.model, gains, inst.A_r, inst.B_r)
    sampled_loop(inst, ctrl, 5.0, 0.001, sigma_r0=inst.sigma0 + 0.05)
    assert not np.allclose(ctrl.B_hat, inst.B_r, atol=1e-3)           # B_hat has moved
    np.testing.assert_allclose(ctrl.M @ ctrl.B_hat, np.eye(2), atol=1e-4)


# -- options against unmodelled actuator dynamics (beyond the paper) ---------------------------
def test_box_projection_keeps_every_adapted_entry_within_its_bounds():
    inst, gains = _saturated_spring(box_fraction=0.25)
    ctrl = SmracController(inst.model, gains, inst.A_r, inst.B_r, u_min=[-1.0], u_max=[1.0])
    h = sampled_loop(inst, ctrl, 30.0, 0.01, sigma_r0=np.array([0.5]))
    for M0, hist in ((inst.A_r, h["A_hat"]), (inst.B_r, h["B_hat"])):
        assert np.all(hist >= M0 - 0.25 * np.abs(M0) - 1e-15) and np.all(hist <= M0 + 0.25 * np.abs(M0) + 1e-15)
    # the unprojected law drifts without bound here (tests above); the box stopped it at a bound and said so
    at_bound = [np.isclose(hist[-1], M0 + f * np.abs(M0), rtol=0, atol=1e-12).any()
                for M0, hist in ((inst.A_r, h["A_hat"]), (inst.B_r, h["B_hat"])) for f in (-0.25, 0.25)]
    assert any(at_bound)
    assert np.any(h["projection"])


def _polar_mass_rates(A_shift=0.0, B_scale=1.0, **option):
    """(instance, controller, u, (A_hat', B_hat')) at one off-reference point of the polar mass."""
    inst = polar_mass()
    ctrl = SmracController(inst.model, SmracGains(-2.0 * np.eye(2), 1.5, np.eye(2), 5.0, 0.5, **option),
                           inst.A_r, inst.B_r)
    ctrl.A_hat, ctrl.B_hat = inst.A_r + A_shift, inst.B_r * B_scale      # Theta_0 stays the initial one
    sig, om, sig_r, om_r = inst.sigma0 + 0.1, inst.omega0 - 0.05, inst.sigma0, inst.omega0
    u = ctrl.command(sig, om, inst.eta, sig_r, om_r, np.zeros(2))
    return inst, ctrl, u, ctrl.estimate_rates(sig, om, inst.eta, sig_r, om_r, u)


def test_normalised_rates_are_the_plain_rates_over_one_plus_kappa_regressor_norm():
    _, _, _, plain = _polar_mass_rates()
    inst, ctrl, u, normalised = _polar_mass_rates(normalize=3.0)
    g = ctrl.last.g
    scale = 1.0 + 3.0 * (g @ g + u @ u)
    np.testing.assert_allclose(normalised[0] * scale, plain[0], rtol=1e-12)
    np.testing.assert_allclose(normalised[1] * scale, plain[1], rtol=1e-12)


def test_e_modification_leaks_towards_the_initial_estimates_in_proportion_to_the_error():
    _, _, _, (A0_dot, B0_dot) = _polar_mass_rates(0.3, 1.2)
    inst, ctrl, _, (A_dot, B_dot) = _polar_mass_rates(0.3, 1.2, e_mod=0.7)
    y_norm = np.linalg.norm(ctrl.last.y)
    np.testing.assert_allclose(A0_dot - A_dot, 0.7 * y_norm * 0.3 * np.ones_like(A_dot), rtol=1e-12)
    np.testing.assert_allclose(B0_dot - B_dot, 0.7 * y_norm * 0.2 * inst.B_r, rtol=1e-12, atol=1e-15)


def test_low_pass_filters_the_adaptive_part_of_the_command():
    """u - u_0 (u_0: the command of the initial estimates) is a first-order low-pass of the
    unfiltered adaptive part: exact discretisation at the sample time."""
    inst = polar_mass()
    dt, w = 0.01, 4.0
    gains = dict(Am=-2.0 * np.eye(2), lam=1.5, R=np.eye(2), Gamma1=5.0, Gamma2=0.5)
    filtered = SmracController(inst.model, SmracGains(**gains, filter_bandwidth=w), inst.A_r, inst.B_r,
                               sample_time=dt)
    h = sampled_loop(inst, filtered, 3.0, dt, sigma_r0=inst.sigma0 + np.array([0.05, 0.04]))
    plain = SmracController(inst.model, SmracGains(**gains), inst.A_r, inst.B_r)
    nominal = SmracController(inst.model, SmracGains(**gains, adapt=False), inst.A_r, inst.B_r)
    beta = 1.0 - np.exp(-w * dt)
    z = np.zeros(2)
    for k in range(len(h["t"])):
        args = (h["sigma"][k], h["omega"][k], inst.eta, h["sigma_r"][k], h["omega_r"][k])
        _, om_r_dot = reference_rates(inst, h["t"][k], h["sigma_r"][k], h["omega_r"][k])
        plain.A_hat, plain.B_hat = h["A_hat"][k], h["B_hat"][k]
        u_raw, u_0 = plain.command(*args, om_r_dot), nominal.command(*args, om_r_dot)
        z = z + beta * (u_raw - u_0 - z)
        np.testing.assert_allclose(h["u"][k], u_0 + z, rtol=0, atol=1e-12)
    assert np.abs(h["A_hat"][-1] - inst.A_r).max() > 1e-3        # it adapted: the filter had work
    with pytest.raises(ValueError, match="sample_time"):
        SmracController(inst.model, SmracGains(**gains, filter_bandwidth=w), inst.A_r, inst.B_r)


def test_hedged_rates_need_the_applied_surfaces():
    inst = polar_mass()
    ctrl = SmracController(inst.model, SmracGains(-2.0 * np.eye(2), 1.5, np.eye(2), 5.0, 0.5, hedge=True),
                           inst.A_r, inst.B_r)
    u = ctrl.command(inst.sigma0, inst.omega0, inst.eta, inst.sigma0, inst.omega0, np.zeros(2))
    with pytest.raises(ValueError, match="applied"):
        ctrl.step_estimates(0.01, u)
