"""The aircraft's structured form equals the paper's 8-state model term by term."""

import numpy as np
import pytest

from smrac_ros.aircraft import model as ac


@pytest.mark.parametrize("name", ["A", "B"])
def test_structured_form_equals_paper_equations(name):
    params = ac.parameter_set(name)
    sm = ac.structured_model(params)
    A, B = ac.a_matrix(params), ac.b_matrix(params)
    rng = np.random.default_rng(11)
    for _ in range(50):
        x = rng.uniform(-1, 1, 8) * np.array([1.5, 0.6, 3, 2, 1, 1, 0.4, 0.2])
        u = rng.uniform(-0.4, 0.4, 3)
        d = rng.standard_normal(3)
        full = ac.state_derivative(params, x, u, d)
        sigma, omega, eta = x[:3], x[3:6], x[6:]
        np.testing.assert_allclose(sm.omega_dot(A, B, sigma, omega, eta, u, d), full[3:6], rtol=0, atol=1e-12)
        # J(sigma) omega equals the paper's Euler-rate equations, written out
        phi, th = sigma[0], sigma[1]
        p, q, r = omega
        euler = [p + q * np.tan(th) * np.sin(phi) + r * np.tan(th) * np.cos(phi),
                 q * np.cos(phi) - r * np.sin(phi),
                 (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th)]
        np.testing.assert_allclose(sm.J(sigma) @ omega, euler, rtol=0, atol=1e-12)
        np.testing.assert_allclose(full[:3], euler, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sm.J_inv(sigma) @ sm.J(sigma), np.eye(3), atol=1e-12)


def test_analytic_J_dot_matches_numeric():
    from smrac_ros.core import StructuredModel
    numeric = StructuredModel(ac.euler_J, lambda *a: None, lambda *a: None)
    rng = np.random.default_rng(5)
    for _ in range(20):
        s, sd = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(ac.euler_J_dot(s, sd), numeric.J_dot(s, sd), atol=1e-9)


def test_set_A_numbers_and_tags():
    params = ac.parameter_set("A")
    B = ac.b_matrix(params)
    assert np.linalg.det(B) == pytest.approx(8264.7, rel=1e-4)        # shared/aircraft/README.md
    assert np.linalg.cond(B) == pytest.approx(7.4, abs=0.05)
    tags = ac.source_tags("A")
    assert set(tags.values()) <= {"V", "D", "A"} and tags["nq"] == "A" and tags["lb"] == "V"
    with pytest.raises(ValueError, match="aircraft.parameter_set"):
        ac.parameter_set("C")


def test_float_rhs_and_rk4_equal_the_term_by_term_model():
    """The plant's fast right-hand side equals state_derivative; rk4_hold converges to the ODE."""
    from scipy.integrate import solve_ivp
    P = ac.parameter_set("A")
    f = ac._float_rhs(P)
    rng = np.random.default_rng(5)
    for _ in range(50):
        x = rng.uniform(-0.6, 0.6, 8)
        u, d = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.1, 0.1, 3)
        np.testing.assert_allclose(f(list(x), list(u), list(d)), ac.state_derivative(P, x, u, d), rtol=1e-13, atol=1e-13)
    x0 = rng.uniform(-0.3, 0.3, 8)
    exact = solve_ivp(lambda t, x: ac.state_derivative(P, x, u, d), (0, 0.01), x0, method="DOP853",
                      rtol=1e-13, atol=1e-14).y[:, -1]
    err = [np.abs(ac.rk4_hold(f, x0, u, d, 0.01, n) - exact).max() for n in (4, 8)]
    assert err[0] < 1e-9 and err[1] < err[0] / 10          # fourth order: 16x per halving
    # the plant's fused integrator is the same RK4
    fused = ac._float_rk4(P)
    for n in (1, 4, 7):
        np.testing.assert_allclose(fused(list(x0), list(u), list(d), 0.01, n), ac.rk4_hold(f, x0, u, d, 0.01, n),
                                   rtol=0, atol=1e-13)
    err = [np.abs(np.array(fused(list(x0), list(u), list(d), 0.01, n)) - exact).max() for n in (4, 8)]
    assert err[0] < 1e-9 and err[1] < err[0] / 10


def test_actuator_is_rate_then_position_limited():
    """First command = initial position; then each period moves at most rate*dt, inside the limits."""
    from smrac_ros.aircraft.plant import AircraftPlant
    import dataclasses
    P = dataclasses.replace(ac.parameter_set("A"), surface_rate=np.radians([40.0, 60.0, 30.0]))   # set A: no rate limit
    plant = AircraftPlant(P, np.zeros(8), np.zeros(3))
    dt = 0.01
    start = 0.5 * P.surface_max
    np.testing.assert_array_equal(plant.actuate(start, dt), start)                  # trimmed start
    far = 10.0 * P.surface_max                                                       # beyond the limits
    pos, expected = start, start
    for _ in range(2000):
        pos = plant.actuate(far, dt)
        expected = np.minimum(expected + P.surface_rate * dt, P.surface_max)
        np.testing.assert_allclose(pos, expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(pos, P.surface_max)                               # held at the stop
    small = P.surface_max - 0.1 * P.surface_rate * dt                                # within one period's travel
    np.testing.assert_allclose(plant.actuate(small, dt), small, rtol=0, atol=1e-15)
    low = plant.actuate(10.0 * P.surface_min, dt)
    np.testing.assert_allclose(low, small - P.surface_rate * dt, rtol=0, atol=1e-15)
    # set A as shipped (no rate limit): position limits only
    free = AircraftPlant(ac.parameter_set("A"), np.zeros(8), np.zeros(3))
    free.actuate(np.zeros(3), dt)
    np.testing.assert_array_equal(free.actuate(far, dt), P.surface_max)
    np.testing.assert_allclose(free.actuate(-0.5 * P.surface_max, dt), -0.5 * P.surface_max, rtol=0, atol=1e-15)
