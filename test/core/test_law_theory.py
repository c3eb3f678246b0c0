"""The SMRAC core held to the paper's theory on two instances of the class (n = 3 and n = 2)."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from smrac_ros.core import SmracController, SmracGains
from smrac_ros.core.law import error_signals
from support.systems import closed_loop, polar_mass, spacecraft, y_of

INSTANCES = {"spacecraft": spacecraft, "polar_mass": polar_mass}


def _Am(n):
    # a non-diagonal, non-normal Hurwitz matrix, so that the test sees the whole of A_m
    Am = -2.0 * np.eye(n) - 0.5 * np.diag(np.arange(n))
    Am[0, -1] += 0.8
    return Am


def _gains(n, **kw):
    return SmracGains(_Am(n), 1.5, np.eye(n), kw.pop("Gamma1", 5.0), kw.pop("Gamma2", 2.0), **kw)


def _offsets(inst):
    """Reference ICs away from the plant's, so that y(0) != 0."""
    return inst.sigma0 + 0.05 * np.arange(1, inst.n + 1), inst.omega0 - 0.03


@pytest.mark.parametrize("name", INSTANCES)
def test_exact_parameters_give_y_equal_expm_Am_t_y0(name):
    """Eqs. (9)-(13): with A_hat = A, B_hat = B and d = 0, y(t) = exp(A_m t) y(0)."""
    inst = INSTANCES[name]()
    gains = _gains(inst.n, adapt=False)
    ctrl = SmracController(inst.model, gains, inst.A, inst.B)
    sig_r0, om_r0 = _offsets(inst)
    t_eval = np.linspace(0.0, 3.0, 31)
    sol, unpack, _ = closed_loop(inst, ctrl, 3.0, sig_r0, om_r0, adapt=False, t_eval=t_eval)
    y0 = y_of(inst, gains.lam, *unpack(sol.y[:, 0])[:4])
    assert np.linalg.norm(y0) > 0.05
    for k, t in enumerate(sol.t):
        y = y_of(inst, gains.lam, *unpack(sol.y[:, k])[:4])
        np.testing.assert_allclose(y, scipy.linalg.expm(gains.Am * t) @ y0, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", INSTANCES)
def test_ideal_adaptation_lyapunov_nonincreasing_and_tracking_converges(name):
    """Eqs. (19)-(22): V never increases, dV/dt = -y^T R y, and the tracking error goes to zero."""
    inst = INSTANCES[name]()
    gains = _gains(inst.n, Gamma1=500.0, Gamma2=0.05)
    ctrl = SmracController(inst.model, gains, inst.A_r, inst.B_r)    # nominal = wrong estimates
    sig_r0, om_r0 = _offsets(inst)
    t_end = 40.0
    t_eval = np.linspace(0.0, t_end, 4001)        # dense enough for the L2 budget quadrature below
    sol, unpack, rhs = closed_loop(inst, ctrl, t_end, sig_r0, om_r0, t_eval=t_eval, rtol=1e-10, atol=1e-11)
    V = []
    for k in range(sol.t.size):
        sig, om, sig_r, om_r, A_hat, B_hat = unpack(sol.y[:, k])
        ctrl.A_hat, ctrl.B_hat = A_hat, B_hat
        V.append(ctrl.lyapunov(y_of(inst, gains.lam, sig, om, sig_r, om_r), inst.A, inst.B))
    V = np.array(V)
    assert np.all(np.diff(V) <= 1e-8 * V[0]), np.diff(V).max()
    assert V[-1] < V[0]

    # dV/dt from the state derivative, at sampled states, against Eq. (20)
    m = inst.model
    for k in range(0, sol.t.size, 400):
        t, z = sol.t[k], sol.y[:, k]
        sig, om, sig_r, om_r, A_hat, B_hat = unpack(z)
        dz = rhs(t, z)
        d_sig, d_om, d_sig_r, d_om_r, d_A, d_B = unpack(dz)
        y = y_of(inst, gains.lam, sig, om, sig_r, om_r)
        y_dot = (m.J_dot(sig, d_sig) @ om + m.J(sig) @ d_om - m.J_dot(sig_r, d_sig_r) @ om_r
                 - m.J(sig_r) @ d_om_r + gains.lam * (d_sig - d_sig_r))
        A_t, B_t = A_hat - inst.A, B_hat - inst.B
        V_dot = (2 * y @ gains.P @ y_dot
                 + 2 * np.trace(A_t.T @ np.linalg.solve(gains.Gamma1, d_A))
                 + 2 * np.trace(B_t.T @ np.linalg.solve(gains.Gamma2, d_B)))
        assert V_dot == pytest.approx(-y @ gains.R @ y, rel=1e-6, abs=1e-12)

    # y -> 0 by Barbalat: y is in L2 with the exact budget int_0^T y^T R y dt = V(0) - V(T)
    # (Eq. 20 integrated), y' is bounded, and the error has fallen far below its initial value.
    # Without persistent excitation the theory gives no rate, so no rate is asserted.
    y = np.array([y_of(inst, gains.lam, *unpack(z)[:4]) for z in sol.y.T])
    yRy = np.einsum("ki,ij,kj->k", y, gains.R, y)
    budget = scipy.integrate.simpson(yRy, x=sol.t)
    assert budget == pytest.approx(V[0] - V[-1], rel=2e-3)
    y_norm = np.linalg.norm(y, axis=1)
    quarter = sol.t.size // 4
    assert y_norm[-quarter:].max() < 0.05 * y_norm[0]
    assert np.trapezoid(yRy[2 * quarter:], sol.t[2 * quarter:]) < 0.02 * budget


@pytest.mark.parametrize("name", INSTANCES)
def test_eq13_equals_direct_form(name):
    """phi of Eq. (13) gives omega_dot_des = J^-1 (A_m y + sigma_r_ddot - lambda s_dot - J_dot omega)."""
    inst = INSTANCES[name]()
    gains = _gains(inst.n)
    m = inst.model
    rng = np.random.default_rng(3)
    for _ in range(20):
        sig = inst.sigma0 + 0.2 * rng.standard_normal(inst.n)
        om = rng.standard_normal(inst.n)
        sig_r = inst.sigma0 + 0.2 * rng.standard_normal(inst.n)
        om_r = rng.standard_normal(inst.n)
        om_r_dot = rng.standard_normal(inst.n)
        e = error_signals(m, gains.lam, gains.Am, sig, om, None, sig_r, om_r, om_r_dot)
        omega_dot_des = om_r_dot + gains.Am @ e.x + e.phi        # Eq. (10): x' = A_m x + phi
        J, J_r = m.J(sig), m.J(sig_r)
        sig_dot, sig_r_dot = J @ om, J_r @ om_r
        sig_r_ddot = m.J_dot(sig_r, sig_r_dot) @ om_r + J_r @ om_r_dot
        s_dot = sig_dot - sig_r_dot
        direct = np.linalg.solve(J, gains.Am @ e.y + sig_r_ddot - gains.lam * s_dot
                                 - m.J_dot(sig, sig_dot) @ om)
        np.testing.assert_allclose(omega_dot_des, direct, rtol=0, atol=1e-10)
        # y = J (x + s~), text after Eq. (11)
        np.testing.assert_allclose(e.y, J @ (e.x + e.s_tilde), rtol=0, atol=1e-12)
        # the controller's folded evaluation equals Eq. (17) on the term-by-term psi
        A_hat = inst.A_r + 0.1 * rng.standard_normal(inst.A_r.shape)
        ctrl = SmracController(m, gains, A_hat, inst.B_r)
        u = ctrl.command(sig, om, None, sig_r, om_r, om_r_dot)
        np.testing.assert_allclose(u, np.linalg.solve(inst.B_r, e.psi - A_hat @ e.g), rtol=0, atol=1e-10)
        np.testing.assert_allclose(ctrl.last.y, e.y, rtol=0, atol=1e-12)


def test_finite_difference_J_dot_matches_analytic():
    """Without J_dot the model differentiates J numerically to about 1e-8 or better."""
    inst = spacecraft()
    analytic = inst.model.J_dot
    from smrac_ros.core import StructuredModel
    numeric = StructuredModel(inst.model.J, inst.model.g, inst.model.H)
    rng = np.random.default_rng(0)
    for _ in range(20):
        sig, sig_dot = 0.5 * rng.standard_normal(3), 3.0 * rng.standard_normal(3)
        np.testing.assert_allclose(numeric.J_dot(sig, sig_dot), analytic(sig, sig_dot), rtol=0, atol=1e-9)
