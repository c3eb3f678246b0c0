"""Instances of the structured class used by the core tests (not the aircraft).

- ``spacecraft``: rigid body, modified Rodrigues parameters (n = 3, p = 6), analytic J_dot.
- ``polar_mass``: point mass, polar position / Cartesian velocity (n = 2, p = 5), J_dot by
  finite differences.
- ``scalar_spring``: n = 1 mass-spring, used for saturation-driven parameter drift.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from smrac_ros.core import SmracController, StructuredModel


@dataclass
class Instance:
    """A test instance: the known structure, true parameters and a reference input."""

    model: StructuredModel
    A: np.ndarray            # true A
    B: np.ndarray            # true B
    A_r: np.ndarray          # reference-model (nominal) A of Eq. (4)
    B_r: np.ndarray          # reference-model (nominal) B of Eq. (4)
    u_r: Callable[[float], np.ndarray]
    sigma0: np.ndarray
    omega0: np.ndarray
    eta: object = None
    d: np.ndarray = field(default=None)

    @property
    def n(self) -> int:
        return self.B.shape[0]


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def spacecraft() -> Instance:
    """Rigid spacecraft in MRPs: sigma' = J(sigma) omega, I omega' = -omega x I omega + u."""

    def J(sig):
        s2 = sig @ sig
        return 0.25 * ((1.0 - s2) * np.eye(3) + 2.0 * _skew(sig) + 2.0 * np.outer(sig, sig))

    def J_dot(sig, sig_dot):
        return 0.25 * (-2.0 * (sig @ sig_dot) * np.eye(3) + 2.0 * _skew(sig_dot)
                       + 2.0 * (np.outer(sig_dot, sig) + np.outer(sig, sig_dot)))

    def g(sig, om, eta):
        p, q, r = om
        return np.array([p * p, q * q, r * r, p * q, p * r, q * r])

    def H(sig, om, eta):
        return -0.05 * om          # a known damping term, to exercise H

    def gyro_coefficients(inertia):
        inv = np.linalg.inv(inertia)
        f = lambda w: -inv @ np.cross(w, inertia @ w)
        e = np.eye(3)
        cols = [f(e[0]), f(e[1]), f(e[2])]
        for i, j in ((0, 1), (0, 2), (1, 2)):
            cols.append(f(e[i] + e[j]) - f(e[i]) - f(e[j]))
        return np.column_stack(cols), inv

    inertia = np.array([[20.0, 1.2, 0.9], [1.2, 17.0, 1.4], [0.9, 1.4, 15.0]])
    inertia_nom = np.diag([16.0, 21.0, 12.0])
    A, B = gyro_coefficients(inertia)
    A_r, B_r = gyro_coefficients(inertia_nom)
    model = StructuredModel(J, g, H, J_dot=J_dot)
    u_r = lambda t: np.array([0.8 * np.sin(0.7 * t), 0.6 * np.cos(0.5 * t), 0.5 * np.sin(0.9 * t + 0.3)])
    return Instance(model, A, B, A_r, B_r, u_r, np.array([0.1, -0.2, 0.15]), np.array([0.02, -0.01, 0.03]))


def polar_mass() -> Instance:
    """Point mass: sigma = (rho, theta), omega = Cartesian velocity, quadratic drag and a bias."""

    def J(sig):
        rho, th = sig
        c, s = np.cos(th), np.sin(th)
        return np.array([[c, s], [-s / rho, c / rho]])

    def g(sig, om, eta):
        speed = np.hypot(om[0], om[1])
        return np.array([om[0], om[1], speed * om[0], speed * om[1], 1.0])

    def H(sig, om, eta):
        return np.array([0.0, -0.3])

    A = np.array([[-0.5, 0.1, -0.2, 0.0, 0.3], [0.05, -0.4, 0.0, -0.2, -0.1]])
    B = np.array([[1.2, 0.3], [-0.2, 0.9]])
    A_r = np.array([[-0.4, 0.0, -0.1, 0.0, 0.0], [0.0, -0.3, 0.0, -0.1, 0.0]])
    B_r = np.eye(2)
    model = StructuredModel(J, g, H)
    u_r = lambda t: np.array([0.5 * np.sin(0.6 * t) + 0.2, 0.4 * np.cos(0.8 * t)])
    return Instance(model, A, B, A_r, B_r, u_r, np.array([2.0, 0.3]), np.array([0.1, 0.2]))


def scalar_spring(k: float = 2.0, c: float = 1.0, b: float = 1.0) -> Instance:
    """n = 1: sigma' = omega, omega' = -k sigma - c omega + b u + d."""
    model = StructuredModel(lambda s: np.eye(1), lambda s, w, e: np.array([s[0], w[0]]),
                            lambda s, w, e: np.zeros(1), J_dot=lambda s, sd: np.zeros((1, 1)))
    A = np.array([[-k, -c]])
    return Instance(model, A, np.array([[b]]), A.copy(), np.array([[b]]),
                    lambda t: np.array([k * 0.5]), np.zeros(1), np.zeros(1))


def reference_rates(inst: Instance, t, sigma_r, omega_r):
    """Eqs. (3)-(4): the reference model driven by u_r(t)."""
    m = inst.model
    sigma_r_dot = m.J(sigma_r) @ omega_r
    omega_r_dot = m.omega_dot(inst.A_r, inst.B_r, sigma_r, omega_r, inst.eta, inst.u_r(t))
    return sigma_r_dot, omega_r_dot


def closed_loop(inst: Instance, ctrl: SmracController, t_end: float, sigma_r0=None, omega_r0=None,
                adapt=True, t_eval=None, rtol=1e-11, atol=1e-12):
    """Integrate plant + reference + estimates with the controller inside the ODE right-hand side.

    Returns the solve_ivp solution and an ``unpack(state)`` function.
    """
    n = inst.n
    p = ctrl.p
    sigma_r0 = inst.sigma0 if sigma_r0 is None else sigma_r0
    omega_r0 = inst.omega0 if omega_r0 is None else omega_r0
    sizes = [n, n, n, n, n * p, n * n]
    cuts = np.cumsum(sizes)[:-1]

    def unpack(z):
        sig, om, sig_r, om_r, a, b = np.split(z, cuts)
        return sig, om, sig_r, om_r, a.reshape(n, p), b.reshape(n, n)

    def rhs(t, z):
        sig, om, sig_r, om_r, A_hat, B_hat = unpack(z)
        sig_r_dot, om_r_dot = reference_rates(inst, t, sig_r, om_r)
        ctrl.A_hat, ctrl.B_hat = A_hat, B_hat
        u = ctrl.command(sig, om, inst.eta, sig_r, om_r, om_r_dot)
        if adapt:
            A_dot, B_dot = ctrl.estimate_rates(sig, om, inst.eta, sig_r, om_r, u)
        else:
            A_dot, B_dot = np.zeros((n, p)), np.zeros((n, n))
        om_dot = inst.model.omega_dot(inst.A, inst.B, sig, om, inst.eta, u, inst.d)
        return np.concatenate([inst.model.J(sig) @ om, om_dot, sig_r_dot, om_r_dot,
                               A_dot.ravel(), B_dot.ravel()])

    z0 = np.concatenate([inst.sigma0, inst.omega0, sigma_r0, omega_r0,
                         ctrl.A_hat.ravel(), ctrl.B_hat.ravel()])
    sol = solve_ivp(rhs, (0.0, t_end), z0, method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval, dense_output=False)
    assert sol.success, sol.message
    return sol, unpack, rhs


def y_of(inst: Instance, lam, sig, om, sig_r, om_r):
    """y = J(sigma) omega - J(sigma_r) omega_r + lambda (sigma - sigma_r)."""
    m = inst.model
    return m.J(sig) @ om - m.J(sig_r) @ om_r + lam * (sig - sig_r)


def sampled_loop(inst: Instance, ctrl: SmracController, t_end: float, dt: float,
                 sigma_r0=None, omega_r0=None, substeps: int = 2):
    """Controller at 1/dt with zero-order hold; plant and reference by RK4 between samples.

    Returns a dict of per-sample arrays: t, sigma, omega, sigma_r, omega_r, y, u, A_hat, B_hat,
    and the flags dead_zone, projection.
    """
    m = inst.model
    sigma_r0 = inst.sigma0 if sigma_r0 is None else sigma_r0
    omega_r0 = inst.omega0 if omega_r0 is None else omega_r0
    z = np.concatenate([inst.sigma0, inst.omega0, sigma_r0, omega_r0]).astype(float)

    def f(t, z, u):
        sig, om, sig_r, om_r = np.split(z, 4)
        sig_r_dot, om_r_dot = reference_rates(inst, t, sig_r, om_r)
        om_dot = m.omega_dot(inst.A, inst.B, sig, om, inst.eta, u, inst.d)
        return np.concatenate([m.J(sig) @ om, om_dot, sig_r_dot, om_r_dot])

    hist = {k: [] for k in ("t", "sigma", "omega", "sigma_r", "omega_r", "y", "u", "A_hat", "B_hat",
                            "dead_zone", "projection")}
    steps = int(round(t_end / dt))
    h = dt / substeps
    for k in range(steps + 1):
        t = k * dt
        sig, om, sig_r, om_r = np.split(z, 4)
        _, om_r_dot = reference_rates(inst, t, sig_r, om_r)
        u = ctrl.command(sig, om, inst.eta, sig_r, om_r, om_r_dot)
        for key, val in (("t", t), ("sigma", sig), ("omega", om), ("sigma_r", sig_r), ("omega_r", om_r),
                         ("y", ctrl.last.y), ("u", u), ("A_hat", ctrl.A_hat), ("B_hat", ctrl.B_hat)):
            hist[key].append(np.array(val, dtype=float))
        if k == steps:
            break
        ctrl.step_estimates(dt, u)
        hist["dead_zone"].append(ctrl.dead_zone_active)
        hist["projection"].append(ctrl.projection_active)
        for i in range(substeps):
            ts = t + i * h
            k1 = f(ts, z, u)
            k2 = f(ts + h / 2, z + h / 2 * k1, u)
            k3 = f(ts + h / 2, z + h / 2 * k2, u)
            k4 = f(ts + h, z + h * k3, u)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return {k: np.array(v) for k, v in hist.items()}
