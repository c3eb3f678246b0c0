"""The reference maneuver: a level, constant-speed, n-g turn with a prescribed heading change.

Two references, both generated from the nominal model so that Eqs. (3)-(4) hold exactly:

``Maneuver``, the continuous design (used by the continuous-time simulator) -- described below;
``HeldInputReference``, the same maneuver as the nominal airplane flies it under a zero-order-hold
input at the control rate (used by the sampled-data simulator and the reference node). The paper's
reference is continuous; a ZOH controller cannot make the plant follow a reference whose u_r
varies inside a period, which leaves a first-order tracking error (0.27 deg at 100 Hz) even with
exact parameters. On the held reference u_r is constant over each period, so with exact
parameters the sampled-data loop reproduces it to round-off.

Generated from the nominal model so that Eqs. (3)-(4) hold exactly. The roll is about the
velocity vector: the bank angle phi_r(t) follows quintic roll-in/roll-out profiles, and the rates
are chosen so that::

    beta_r stays zero:     r cos(a0) = p (sin(a0) + da) + (g0/V) cos(theta) sin(phi)   (beta' = 0)
    theta_r stays theta0:  q = r tan(phi)                                            (theta' = 0)
    phi_r follows the profile: phi' = p + tan(theta)(q sin(phi) + r cos(phi)).

alpha_r then follows the level-turn load from alpha' = q + z_alpha da + G, and psi' =
r / (cos(phi) cos(theta)). The roll-out start is solved for so that the heading change is exact.
u_r = B^-1 (omega_r' - A g - H) by inverse dynamics (Eq. 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.plant import AircraftPlant
from smrac_ros.core import SmracController, SmracGains

_RTOL, _ATOL = 1e-12, 1e-13
_ROLL_OUT_START: dict = {}
_BLOCK = 256                  # grid points of the design evaluated at once by the held reference


@dataclass(frozen=True)
class ManeuverSpec:
    """Timeline of the turn (s, rad)."""

    load_factor: float = 9.0
    heading_change: float = math.pi
    roll_in_start: float = 1.0
    roll_duration: float = 2.0
    duration: float = 20.0

    @property
    def bank(self) -> float:
        """Bank for a level turn at this load factor: arccos(1/n)."""
        return math.acos(1.0 / self.load_factor)


class ReferenceSample:
    """One reference sample: sigma_r, omega_r, omega_r_dot, u_r, alpha_r, beta_r (rad, rad/s)."""

    __slots__ = ("t", "sigma_r", "omega_r", "omega_r_dot", "u_r", "alpha_r", "beta_r")

    def __init__(self, t, sigma_r, omega_r, omega_r_dot, u_r, alpha_r, beta_r):
        self.t, self.sigma_r, self.omega_r, self.omega_r_dot = t, sigma_r, omega_r, omega_r_dot
        self.u_r, self.alpha_r, self.beta_r = u_r, alpha_r, beta_r

    def state(self) -> np.ndarray:
        """The reference 8-state [sigma_r, omega_r, alpha_r, beta_r]."""
        return np.concatenate([self.sigma_r, self.omega_r, [self.alpha_r, self.beta_r]])

    @classmethod
    def from_vector(cls, t: float, v) -> "ReferenceSample":
        """Inverse of :meth:`as_vector` (the /reference/state layout without t_ns)."""
        v = np.asarray(v, dtype=float)
        return cls(t, v[0:3], v[3:6], v[6:9], v[9:12], float(v[12]), float(v[13]))

    def as_vector(self) -> np.ndarray:
        """[sigma_r(3), omega_r(3), omega_r_dot(3), u_r(3), alpha_r, beta_r] (the /reference/state layout)."""
        return np.concatenate([self.sigma_r, self.omega_r, self.omega_r_dot, self.u_r,
                               [self.alpha_r, self.beta_r]])


def _quintic(tau):
    """h, h', h'' of 10 t^3 - 15 t^4 + 6 t^5 on [0, 1] (zero rate and acceleration at the ends)."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10 - 15 * tau + 6 * t2), 30 * t2 * (1 - 2 * tau + t2), 60 * tau * (1 - 3 * tau + 2 * t2))


class Maneuver:
    """The 9-g, 180-deg level turn for the nominal parameters ``params``.

    Parameters
    ----------
    params : AircraftParams
        Nominal model (the reference model of Eqs. 3-4).
    spec : ManeuverSpec
    """

    def __init__(self, params: ac.AircraftParams, spec: ManeuverSpec = ManeuverSpec()) -> None:
        self.params = params
        self.spec = spec
        self.A = ac.a_matrix(params)
        self.B = ac.b_matrix(params)
        self.B_inv = np.linalg.inv(self.B)
        self._g = ac.make_regressor(params)
        self._H = ac.make_H(params)
        if spec.roll_in_start + 2 * spec.roll_duration >= spec.duration:
            raise ValueError("maneuver: roll-in and roll-out do not fit in the duration")
        # the design depends on the flight condition, z_alpha and the spec only: solve once per process
        key = (params.alpha0, params.theta0, params.g_over_V, params["za"], spec)
        if key not in _ROLL_OUT_START:
            _ROLL_OUT_START[key] = self._solve_roll_out_start()
        self.roll_out_start = _ROLL_OUT_START[key]
        self._segments = self._integrate(self.roll_out_start)

    # bank profile ---------------------------------------------------------------------------------
    def _bank(self, t, t_out):
        s = self.spec
        h_in = _quintic((t - s.roll_in_start) / s.roll_duration)
        h_out = _quintic((t - t_out) / s.roll_duration)
        T = s.roll_duration
        return (s.bank * (h_in[0] - h_out[0]), s.bank * (h_in[1] - h_out[1]) / T,
                s.bank * (h_in[2] - h_out[2]) / (T * T))

    def _rates(self, t, da, t_out):
        """p, q, r and their derivatives, alpha' and psi' on the reference (beta = 0, theta = theta0)."""
        P = self.params
        phi, phid, phidd = self._bank(t, t_out)
        th = P.theta0
        a0 = P.alpha0
        gV = P.g_over_V
        tt, ct = math.tan(th), math.cos(th)
        sf, cf = math.sin(phi), math.cos(phi)
        k = math.sin(a0) + da
        D = math.cos(a0) + tt * k / cf
        Nn = phid * k + gV * ct * sf
        r = Nn / D
        p = phid - tt * r / cf
        q = r * sf / cf
        G = gV * (ct * cf - math.cos(th))
        da_dot = q + P["za"] * da + G
        psi_dot = r / (cf * ct)
        Nd = phidd * k + phid * da_dot + gV * ct * cf * phid
        Dd = tt * (da_dot / cf + k * sf * phid / (cf * cf))
        r_dot = (Nd * D - Nn * Dd) / (D * D)
        p_dot = phidd - tt * (r_dot / cf + r * sf * phid / (cf * cf))
        q_dot = r_dot * sf / cf + r * phid / (cf * cf)
        return phi, np.array([p, q, r]), np.array([p_dot, q_dot, r_dot]), da_dot, psi_dot

    def _integrate(self, t_out):
        s = self.spec
        breaks = sorted({0.0, s.roll_in_start, s.roll_in_start + s.roll_duration, t_out,
                         t_out + s.roll_duration, s.duration})
        z = np.array([0.0, 0.0])        # [da, psi]
        segments = []
        for t0, t1 in zip(breaks[:-1], breaks[1:]):
            def f(t, z):
                _, _, _, da_dot, psi_dot = self._rates(t, z[0], t_out)
                return [da_dot, psi_dot]
            sol = solve_ivp(f, (t0, t1), z, method="DOP853", rtol=_RTOL, atol=_ATOL, dense_output=True)
            segments.append((t0, t1, sol.sol))
            z = sol.y[:, -1]
        return segments

    def _solve_roll_out_start(self):
        s = self.spec
        lo = s.roll_in_start + s.roll_duration
        hi = s.duration - s.roll_duration

        def heading_error(t_out):
            segs = self._integrate(t_out)
            return segs[-1][2](s.duration)[1] - s.heading_change
        if heading_error(hi) < 0:
            raise ValueError("maneuver: the heading change cannot be reached within the duration")
        return brentq(heading_error, lo, hi, xtol=1e-12)

    # samples ---------------------------------------------------------------------------------------
    def _state(self, t):
        t = min(max(t, 0.0), self.spec.duration)
        for t0, t1, dense in self._segments:
            if t <= t1:
                return dense(t)
        return self._segments[-1][2](t)

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` (held at the last value after the end)."""
        P = self.params
        tc = min(max(float(t), 0.0), self.spec.duration)
        da, psi = self._state(tc)
        phi, omega, omega_dot, da_dot, _ = self._rates(tc, da, self.roll_out_start)
        sigma = np.array([phi, P.theta0, psi])
        eta = np.array([P.alpha0 + da, 0.0])
        u_r = self.B_inv @ (omega_dot - self.A @ self._g(sigma, omega, eta) - self._H(sigma, omega, eta))
        return ReferenceSample(float(t), sigma, omega, omega_dot, u_r, eta[0], 0.0)

    def kinematics(self, times) -> tuple:
        """sigma_r, omega_r, omega_r_dot (each (N, 3)) at an array of times.

        Equal to :meth:`sample` (tested), with one dense-output evaluation per segment instead of
        one per time: the held reference asks for a block of grid times at once.
        """
        tc = np.clip(np.asarray(times, dtype=float), 0.0, self.spec.duration)
        ends = np.array([seg[1] for seg in self._segments])
        which = np.minimum(np.searchsorted(ends, tc, side="left"), len(ends) - 1)
        z = np.empty((2, tc.size))
        for i, (_, _, dense) in enumerate(self._segments):
            sel = which == i
            if sel.any():
                z[:, sel] = dense(tc[sel])
        sigma, omega, omega_dot = np.empty((tc.size, 3)), np.empty((tc.size, 3)), np.empty((tc.size, 3))
        theta0 = self.params.theta0
        for j in range(tc.size):
            phi, omega[j], omega_dot[j], _, _ = self._rates(float(tc[j]), float(z[0, j]), self.roll_out_start)
            sigma[j] = (phi, theta0, z[1, j])
        return sigma, omega, omega_dot

    def initial_state(self) -> np.ndarray:
        """The reference's 8-state at t = 0."""
        return self.sample(0.0).state()


class HeldInputReference:
    """The maneuver flown by the nominal airplane with a surface command held over each period.

    At t_k = k dt the known-parameter law (Eq. 9, exact nominal A and B, adaptation off) tracks the
    continuous design ``Maneuver``; the resulting command u_r,k is applied through the same actuator
    model and RK4 integrator as the plant (``AircraftPlant``, no disturbance) over [t_k, t_k+1).
    The sample at t_k is the nominal state there, u_r,k, and omega_r_dot = A g + B u_r,k + H
    (its right limit), so Eqs. (3)-(4) hold exactly on every period. Off-grid times integrate
    from the previous grid point.

    Generation is sequential and streaming: one small checkpoint every ``checkpoint_every``
    periods (about 0.2 kB) keeps random access cheap. The on-grid samples of the first
    ``memo_steps`` periods (0.1 kB each) are also kept, so that every later run on the same
    reference (a campaign flies one per member and law, many times) reads them instead of
    flying the nominal airplane again; the values are those the generation gives, bit for bit.

    Parameters
    ----------
    design : Maneuver
        The continuous design to follow (its nominal parameters are the reference model).
    dt_ns : int
        Control period [ns].
    substeps : int
        RK4 substeps per period (the plant's).
    Am_diag, lam : float
        Gains of the generating law (fast, so that the reference stays within a fraction of a
        degree of the design; its heading change is exact once the roll-out has settled).
    checkpoint_every : int
        Periods between two checkpoints.
    memo_steps : int
        On-grid samples kept (the default, 2e5 periods, is 33 min at 100 Hz and at most 22 MB).
    """

    def __init__(self, design: Maneuver, dt_ns: int, substeps: int, Am_diag: float = -5.0,
                 lam: float = 2.5, checkpoint_every: int = 500, memo_steps: int = 200_000) -> None:
        self.design = design
        self.params = design.params
        self.roll_out_start = design.roll_out_start
        self.dt_ns = int(dt_ns)
        self.dt = self.dt_ns * 1e-9
        self.substeps = int(substeps)
        eye = np.eye(3)
        gains = SmracGains(Am_diag * eye, lam, eye, eye, eye, adapt=False)
        P = self.params
        self._law = SmracController(ac.structured_model(P), gains, design.A, design.B,
                                    u_min=P.surface_min, u_max=P.surface_max)
        self._plant = AircraftPlant(P, design.initial_state(), np.zeros(3), self.substeps)
        self._every = int(checkpoint_every)
        self._checkpoints = {}
        self._k = -1                 # grid index of the current (x, surfaces); -1: not started
        self._u = None
        self._block_start, self._block = -_BLOCK, None     # design kinematics on a block of the grid
        self._memo_steps = int(memo_steps)
        self._memo = []              # (sigma, omega, omega_dot, u, alpha, beta) at t_k, k = 0, 1, ...

    def _restart(self, k: int) -> None:
        """Go back to the last checkpoint at or before grid index ``k`` (or to t = 0)."""
        c = max((i for i in self._checkpoints if i <= k), default=None)
        if c is None:
            self._plant.x = self.design.initial_state()
            self._plant.surfaces = np.zeros(3)
            self._plant._first = True
            self._k, self._u = -1, None
        else:
            x, u = self._checkpoints[c]
            self._plant.x, self._plant.surfaces, self._plant._first = x.copy(), u.copy(), False
            self._k, self._u = c, u.copy()

    def _command(self, k: int) -> np.ndarray:
        x = self._plant.x
        i = k - self._block_start
        if not 0 <= i < _BLOCK:
            self._block_start, i = k, 0
            self._block = self.design.kinematics(np.arange(k, k + _BLOCK) * self.dt_ns * 1e-9)
        sig, om, om_dot = self._block
        return self._law.command(x[0:3], x[3:6], x[6:8], sig[i], om[i], om_dot[i])

    def _grid(self, k: int):
        """(x_k, u_k): the nominal state at t_k and the surfaces held over [t_k, t_k+1)."""
        if k < self._k:
            self._restart(k)
        while self._k < k:
            if self._k >= 0:
                self._plant.integrate(self._u, self.dt)
            self._k += 1
            self._u = self._plant.actuate(self._command(self._k), self.dt).copy()
            if self._k % self._every == 0:
                self._checkpoints[self._k] = (self._plant.x.copy(), self._u.copy())
        return self._plant.x, self._u

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` [s] (t < 0 is taken as 0)."""
        t = max(float(t), 0.0)
        k = int(math.floor(t / self.dt + 1e-9))
        tau = t - k * self.dt
        on_grid = tau <= 1e-12
        if on_grid and k < len(self._memo):
            sigma, omega, omega_dot, u, alpha, beta = self._memo[k]
            return ReferenceSample(t, sigma.copy(), omega.copy(), omega_dot.copy(), u.copy(), alpha, beta)
        x, u = self._grid(k)
        if not on_grid:
            n = max(1, int(math.ceil(self.substeps * tau / self.dt)))
            x = np.array(self._plant._rk4(x.tolist(), u.tolist(), [0.0, 0.0, 0.0], tau, n))
        omega_dot = np.array(self._plant._rhs(x.tolist(), u.tolist(), (0.0, 0.0, 0.0))[3:6])
        sample = ReferenceSample(t, x[0:3].copy(), x[3:6].copy(), omega_dot, u.copy(), float(x[6]), float(x[7]))
        if on_grid and k == len(self._memo) and k < self._memo_steps:
            self._memo.append((sample.sigma_r.copy(), sample.omega_r.copy(), omega_dot.copy(), sample.u_r.copy(),
                               sample.alpha_r, sample.beta_r))
        return sample

    def initial_state(self) -> np.ndarray:
        """The reference's 8-state at t = 0 (that of the design)."""
        return self.design.initial_state()

