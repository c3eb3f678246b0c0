"""The paper's 8-state F/A-18-like model and its structured form (simulation example).

State x = [phi, theta, psi, p, q, r, alpha, beta] (rad, rad/s); surfaces u = [aileron, rudder,
elevator] (rad). Structured form (Eqs. 1-2): sigma = [phi, theta, psi], omega = [p, q, r],
eta = [alpha, beta], H = [-i1 q r, i2 p r, -i3 p q], and A g collects the rest with the regressor

    g = [beta, q, r, beta*da, r*da, p, da, p*beta, G, p*da],   da = alpha - alpha0,
    G = (g0/V)(cos(theta) cos(phi) - cos(theta0)).

Paper note: its first listing multiplies the gravity term of q' by m_alpha; its second listing
and its derivation use m_alphadot. We implement m_alphadot (``mad``).

Optional pitch terms (``controller.pitch_terms``; the class allows any g): ``AircraftParams.pitch_terms`` appends
columns to g that only the pitch row of A uses, a constant 1 (an unmodelled pitching moment: thrust
line, trim offset) and hinges max(0, alpha - alpha_k) at the breakpoints of a tabulated C_m(alpha).
Their coefficients live in ``derivatives`` under the terms' names. The 8-state plant, the kernels
and the reference design are the paper's model and ignore them (``paper_structure``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Dict, Optional, Tuple

import numpy as np
import yaml

from smrac_ros.aircraft import batch_kernel
from smrac_ros.core import StructuredModel
from smrac_ros.core.model import LawTerms, MemberModels

DERIVATIVES = ("lb", "lq", "lr", "lba", "lra", "lp", "i1", "lda", "ldr", "mba", "mbq", "mad", "i2",
               "mde", "za", "yb", "nb", "nr", "np", "npa", "i3", "nq", "nda", "ndr")
WELL_KNOWN = ("za", "yb")                      # paper: "usually well known"
REGRESSOR_LABELS = ("beta", "q", "r", "beta*da", "r*da", "p", "da", "p*beta", "G", "p*da")
STATE_LABELS = ("phi", "theta", "psi", "p", "q", "r", "alpha", "beta")
SURFACE_LABELS = ("aileron", "rudder", "elevator")

# Where each derivative sits in A (row, regressor column) and B (row, surface column).
A_LAYOUT = {"lb": (0, 0), "lq": (0, 1), "lr": (0, 2), "lba": (0, 3), "lra": (0, 4), "lp": (0, 5),
            "mbq": (1, 1), "mba": (1, 6), "mad": (1, 8),
            "nb": (2, 0), "nq": (2, 1), "nr": (2, 2), "np": (2, 5), "npa": (2, 9)}
# -mad multiplies p*beta in q'; handled in a_matrix.
B_LAYOUT = {"lda": (0, 0), "ldr": (0, 1), "mde": (1, 2), "nda": (2, 0), "ndr": (2, 1)}


@dataclass(frozen=True)
class PitchTerm:
    """An extra column of g used by the pitch row only: 1 (``breakpoint`` None) or max(0, alpha - breakpoint)."""

    name: str                           # its coefficient's key in AircraftParams.derivatives
    breakpoint: Optional[float] = None  # rad, absolute alpha

    @property
    def label(self) -> str:
        if self.breakpoint is None:
            return "1"
        return f"max(0,alpha-{math.degrees(self.breakpoint):g}deg)"

    def value(self, alpha: float) -> float:
        return 1.0 if self.breakpoint is None else max(0.0, alpha - self.breakpoint)


def make_pitch_terms(kind: str, hinges_deg=()) -> Tuple[PitchTerm, ...]:
    """The terms of ``controller.pitch_terms``: "none", "bias", "hinges" or "bias_hinges"."""
    out = []
    if kind in ("bias", "bias_hinges"):
        out.append(PitchTerm("m_bias"))
    if kind in ("hinges", "bias_hinges"):
        out += [PitchTerm(f"m_hinge_{a:g}", math.radians(a)) for a in hinges_deg]
    return tuple(out)


@lru_cache(maxsize=None)
def _sets() -> dict:
    with open(Path(__file__).with_name("sets.yaml")) as fh:
        return yaml.safe_load(fh)


@dataclass
class AircraftParams:
    """Derivatives and flight condition of one airplane (angles in rad internally)."""

    derivatives: Dict[str, float]
    airspeed: float                    # ft/s
    g0: float                          # ft/s^2
    alpha0: float                      # rad
    theta0: float                      # rad
    surface_min: np.ndarray = field(default_factory=lambda: np.full(3, -np.inf))   # rad
    surface_max: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))    # rad
    surface_rate: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))   # rad/s
    name: str = "A"
    pitch_terms: Tuple[PitchTerm, ...] = ()   # extra pitch-row columns of g (module docstring)

    @property
    def g_over_V(self) -> float:
        return self.g0 / self.airspeed

    def __getitem__(self, key: str) -> float:
        return self.derivatives[key]

    def with_derivatives(self, derivatives: Dict[str, float]) -> "AircraftParams":
        """A copy with other derivative values (e.g. the perturbed plant)."""
        return AircraftParams(dict(derivatives), self.airspeed, self.g0, self.alpha0, self.theta0,
                              self.surface_min.copy(), self.surface_max.copy(),
                              self.surface_rate.copy(), self.name, self.pitch_terms)

    def with_pitch_terms(self, terms: Tuple[PitchTerm, ...], values: Dict[str, float]) -> "AircraftParams":
        """A copy whose regressor has the extra pitch ``terms``, their coefficients from ``values`` (default 0)."""
        d = {k: v for k, v in self.derivatives.items() if k in DERIVATIVES}
        d.update({t.name: float(values.get(t.name, 0.0)) for t in terms})
        out = self.with_derivatives(d)
        out.pitch_terms = tuple(terms)
        return out

    def paper_structure(self) -> "AircraftParams":
        """The same airplane in the paper's structure (no extra pitch terms)."""
        return self.with_pitch_terms((), {})


def parameter_set(name: str) -> AircraftParams:
    """Set "A" (default, Schy-Hannah) or "B" (public F/A-18 data) from ``sets.yaml``."""
    sets = _sets()
    if name not in sets:
        raise ValueError(f"aircraft.parameter_set: must be one of {sorted(sets)}, got {name!r}")
    s = sets[name]
    fc = s["flight_condition"]
    d2r = math.pi / 180.0
    return AircraftParams(
        derivatives={k: float(v[0]) for k, v in s["derivatives"].items()},
        airspeed=float(fc["airspeed_fps"][0]), g0=float(fc["g0_fps2"][0]),
        alpha0=float(fc["alpha0_deg"][0]) * d2r, theta0=float(fc["theta0_deg"][0]) * d2r,
        surface_min=np.radians(s["surface_min_deg"][0]), surface_max=np.radians(s["surface_max_deg"][0]),
        surface_rate=np.radians(s["surface_rate_dps"][0]), name=name)


def source_tags(name: str) -> Dict[str, str]:
    """The [V]/[D]/[A] tag of every number of a set."""
    s = _sets()[name]
    tags = {k: v[1] for k, v in s["derivatives"].items()}
    tags.update({k: v[1] for k, v in s["flight_condition"].items()})
    for k in ("surface_min_deg", "surface_max_deg", "surface_rate_dps"):
        tags[k] = s[k][1]
    return tags


# -- kinematics (Euler 3-2-1) -----------------------------------------------------------------
def euler_J(sigma) -> np.ndarray:
    """J(sigma) of Eq. (1) for sigma = [phi, theta, psi]."""
    sf, cf = math.sin(sigma[0]), math.cos(sigma[0])
    tt, ct = math.tan(sigma[1]), math.cos(sigma[1])
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def euler_J_inv(sigma) -> np.ndarray:
    """Analytic inverse of :func:`euler_J` (singular only at theta = +-90 deg)."""
    sf, cf = math.sin(sigma[0]), math.cos(sigma[0])
    st, ct = math.sin(sigma[1]), math.cos(sigma[1])
    return np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


def euler_J_dot(sigma, sigma_dot) -> np.ndarray:
    """dJ/dt along sigma_dot, analytic."""
    sf, cf = math.sin(sigma[0]), math.cos(sigma[0])
    st, ct = math.sin(sigma[1]), math.cos(sigma[1])
    tt, sec2 = st / ct, 1.0 / (ct * ct)
    fd, td = sigma_dot[0], sigma_dot[1]
    return np.array([
        [0.0, cf * tt * fd + sf * sec2 * td, -sf * tt * fd + cf * sec2 * td],
        [0.0, -sf * fd, -cf * fd],
        [0.0, cf / ct * fd + sf * st * sec2 * td, -sf / ct * fd + cf * st * sec2 * td],
    ])


# -- structured form ----------------------------------------------------------------------------
def gravity_term(params: AircraftParams, phi: float, theta: float) -> float:
    """G = (g0/V)(cos(theta) cos(phi) - cos(theta0))."""
    return params.g_over_V * (math.cos(theta) * math.cos(phi) - math.cos(params.theta0))


def regressor_labels(params: AircraftParams) -> Tuple[str, ...]:
    """The columns of g (and of A): ``REGRESSOR_LABELS`` and any extra pitch terms."""
    return REGRESSOR_LABELS + tuple(t.label for t in params.pitch_terms)


def make_regressor(params: AircraftParams):
    """g(sigma, omega, eta) with eta = [alpha, beta] (plus the extra pitch terms' columns, if any)."""
    alpha0, gV, c0 = params.alpha0, params.g_over_V, math.cos(params.theta0)
    terms = params.pitch_terms

    def g(sigma, omega, eta):
        p, q, r = omega
        da = eta[0] - alpha0
        b = eta[1]
        G = gV * (math.cos(sigma[1]) * math.cos(sigma[0]) - c0)
        return np.array([b, q, r, b * da, r * da, p, da, p * b, G, p * da])

    def g_extended(sigma, omega, eta):
        return np.array(g(sigma, omega, eta).tolist() + [t.value(eta[0]) for t in terms])
    return g_extended if terms else g


def make_H(params: AircraftParams):
    """Inertial coupling H(sigma, omega) = [-i1 q r, i2 p r, -i3 p q]."""
    i1, i2, i3 = params["i1"], params["i2"], params["i3"]

    def H(sigma, omega, eta):
        p, q, r = omega
        return np.array([-i1 * q * r, i2 * p * r, -i3 * p * q])
    return H


def a_matrix(params: AircraftParams) -> np.ndarray:
    """A (3 x 10, or 3 x 10+k with k extra pitch terms) in the column order of ``regressor_labels``."""
    A = np.zeros((3, 10 + len(params.pitch_terms)))
    for k, (i, j) in A_LAYOUT.items():
        A[i, j] = params[k]
    A[1, 7] = -params["mad"]          # -m_alphadot p beta
    for j, t in enumerate(params.pitch_terms):
        A[1, 10 + j] = params[t.name]
    return A


def b_matrix(params: AircraftParams) -> np.ndarray:
    """B (3 x 3): rows p', q', r'; columns aileron, rudder, elevator."""
    B = np.zeros((3, 3))
    for k, (i, j) in B_LAYOUT.items():
        B[i, j] = params[k]
    return B


def structure_masks(params: Optional[AircraftParams] = None):
    """Structurally nonzero entries of A and B: the ones worth adapting (``params``: its extra pitch terms)."""
    extra = len(params.pitch_terms) if params is not None else 0
    A = np.zeros((3, 10 + extra), dtype=bool)
    for i, j in A_LAYOUT.values():
        A[i, j] = True
    A[1, 7] = True
    A[1, 10:] = True
    B = np.zeros((3, 3), dtype=bool)
    for i, j in B_LAYOUT.values():
        B[i, j] = True
    return A, B


def structured_model(params: AircraftParams) -> StructuredModel:
    """The aircraft as a core :class:`StructuredModel` (analytic J_inv and J_dot), which a batch of
    airframes evaluates at once (:class:`Airframes`)."""
    model = StructuredModel(euler_J, make_regressor(params), make_H(params), J_dot=euler_J_dot,
                            J_inv=euler_J_inv, stack=Airframes.of)
    model.airframe = params
    return model


class Airframes:
    """N airframes' structured models over a leading member axis (``StructuredModel.stack``): the law's
    terms of all members in one compiled pass (``batch_kernel.law_terms``). Airframes with extra pitch
    terms go member by member (``core.model.MemberModels``)."""

    def __init__(self, params) -> None:
        self.params = list(params)
        col = lambda values: np.array(values, dtype=float)      # noqa: E731
        self._i = [col([P[k] for P in self.params]) for k in ("i1", "i2", "i3")]
        self._alpha0 = col([P.alpha0 for P in self.params])
        self._gV = col([P.g_over_V for P in self.params])
        self._c0 = np.cos(col([P.theta0 for P in self.params]))

    @classmethod
    def of(cls, models):
        """The batched form of ``models`` (each ``structured_model``'s)."""
        params = [m.airframe for m in models]
        if any(P.pitch_terms for P in params):
            return MemberModels(models)
        return cls(params)

    def law_terms(self, sigma, omega, eta, sigma_r, omega_r):
        return LawTerms(*batch_kernel.law_terms(sigma, omega, eta, sigma_r, omega_r, *self._i, self._alpha0, self._gV, self._c0))

    def keep(self, rows) -> "Airframes":
        """The airframes of members ``rows`` only."""
        return Airframes([self.params[i] for i in rows])


def alpha_beta_rates(params: AircraftParams, x) -> np.ndarray:
    """alpha' and beta' of the paper's model (stability axes)."""
    phi, theta, _, p, q, r, alpha, beta = x
    da = alpha - params.alpha0
    G = gravity_term(params, phi, theta)
    alpha_dot = q - p * beta + params["za"] * da + G
    beta_dot = (params["yb"] * beta + p * (math.sin(params.alpha0) + da) - r * math.cos(params.alpha0)
                + params.g_over_V * math.cos(theta) * math.sin(phi))
    return np.array([alpha_dot, beta_dot])


def state_derivative(params: AircraftParams, x, surfaces, d=None) -> np.ndarray:
    """Full 8-state right-hand side written term by term from the paper's listing."""
    phi, theta, psi, p, q, r, alpha, beta = x
    P = params.derivatives
    da = alpha - params.alpha0
    b = beta
    G = gravity_term(params, phi, theta)
    dA, dR, dE = surfaces
    p_dot = (P["lb"] * b + P["lq"] * q + P["lr"] * r + (P["lba"] * b + P["lra"] * r) * da + P["lp"] * p
             - P["i1"] * q * r + P["lda"] * dA + P["ldr"] * dR)
    q_dot = P["mba"] * da + P["mbq"] * q + P["i2"] * p * r - P["mad"] * p * b + P["mad"] * G + P["mde"] * dE
    r_dot = (P["nb"] * b + P["nr"] * r + P["np"] * p + P["npa"] * p * da - P["i3"] * p * q + P["nq"] * q
             + P["nda"] * dA + P["ndr"] * dR)
    rates = np.array([p_dot, q_dot, r_dot])
    if d is not None:
        rates = rates + d
    sigma_dot = euler_J(x[:3]) @ np.array([p, q, r])
    return np.concatenate([sigma_dot, rates, alpha_beta_rates(params, x)])


# -- fast integration (pure floats) -----------------------------------------------------------
def _scalar_rhs(params: AircraftParams):
    """``(f, forcing)``: the right-hand side of :func:`state_derivative` in Python floats.

    ``f(phi, theta, p, q, r, alpha, beta, fp, fq, fr) -> tuple`` of the 8 derivatives (psi does
    not enter them), with the surface and disturbance terms of p', q', r' passed in as
    ``forcing(u, d) -> (fp, fq, fr)``: they are held over a control period, so the integrator
    sums them once per step. numpy's per-call overhead dominates on 8-vectors; this is ~4x faster.
    """
    P = params.derivatives
    lb, lq, lr, lba, lra, lp, i1, lda, ldr = (P[k] for k in ("lb", "lq", "lr", "lba", "lra", "lp", "i1", "lda", "ldr"))
    mba, mbq, i2, mad, mde = (P[k] for k in ("mba", "mbq", "i2", "mad", "mde"))
    nb, nr, np_, npa, i3, nq, nda, ndr = (P[k] for k in ("nb", "nr", "np", "npa", "i3", "nq", "nda", "ndr"))
    za, yb = P["za"], P["yb"]
    a0 = params.alpha0
    sa0, ca0 = math.sin(a0), math.cos(a0)
    gV, c0 = params.g_over_V, math.cos(params.theta0)
    sin, cos = math.sin, math.cos

    def forcing(u, d):
        dA, dR, dE = u
        return lda * dA + ldr * dR + d[0], mde * dE + d[1], nda * dA + ndr * dR + d[2]

    def f(phi, theta, p, q, r, alpha, b, fp, fq, fr):
        da = alpha - a0
        sf, cf, st, ct = sin(phi), cos(phi), sin(theta), cos(theta)
        G = gV * (ct * cf - c0)
        w = q * sf + r * cf
        return (p + w * st / ct, q * cf - r * sf, w / ct,
                lb * b + lq * q + lr * r + (lba * b + lra * r) * da + lp * p - i1 * q * r + fp,
                mba * da + mbq * q + i2 * p * r - mad * p * b + mad * G + fq,
                nb * b + nr * r + np_ * p + npa * p * da - i3 * p * q + nq * q + fr,
                q - p * b + za * da + G,
                yb * b + p * (sa0 + da) - r * ca0 + gV * ct * sf)
    return f, forcing


def _float_rhs(params: AircraftParams):
    """``f(x, u, d) -> list`` equal to :func:`state_derivative`, in Python floats.

    The reference generator evaluates omega_r' with it; tests hold it to state_derivative.
    """
    f, forcing = _scalar_rhs(params)

    def rhs(x, u, d):
        phi, theta, _, p, q, r, alpha, b = x
        return list(f(phi, theta, p, q, r, alpha, b, *forcing(u, d)))
    return rhs


def rk4_hold(rhs, x, u, d, dt: float, substeps: int) -> np.ndarray:
    """Integrate x' = rhs(x, u, d) over ``dt`` with u, d held: ``substeps`` classical RK4 steps."""
    h = dt / substeps
    h2, h6 = 0.5 * h, h / 6.0
    x = list(map(float, x))
    u = list(map(float, u))
    d = list(map(float, d))
    for _ in range(substeps):
        k1 = rhs(x, u, d)
        k2 = rhs([a + h2 * b for a, b in zip(x, k1)], u, d)
        k3 = rhs([a + h2 * b for a, b in zip(x, k2)], u, d)
        k4 = rhs([a + h * b for a, b in zip(x, k3)], u, d)
        x = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    return np.array(x)


def _float_rk4(params: AircraftParams):
    """``step(x, u, d, dt, substeps, stage_u=None) -> list``: :func:`rk4_hold` of :func:`_float_rhs`, fused.

    The plant's hot loop (16 right-hand sides per 100 Hz step). Same classical RK4 as
    rk4_hold, but the right-hand side works on scalars (psi does not enter it), the stage
    states are built inline, and the held surface/disturbance terms are summed once per call:
    about half the cost. Tests hold it to rk4_hold (1e-13) and to fourth-order convergence.

    ``stage_u``, when given, is the surface position at the 2 * substeps + 1 stage times
    j * h / 2 of the period (a lagged actuator, ``smrac_ros.systems.actuators``): the RK4 of a
    non-autonomous system, k1 at t, k2 and k3 at t + h/2, k4 at t + h. ``u`` is then unused.
    """
    f, forcing = _scalar_rhs(params)

    def step(x, u, d, dt: float, substeps: int, stage_u=None) -> list:
        staged = stage_u is not None
        if staged:
            Fs = [forcing(us, d) for us in stage_u]
            cp, cq, cr = Fs[0]
        else:                                      # held over the period: the same terms at every stage
            ap, aq, ar = bp, bq, br = cp, cq, cr = forcing(u, d)
        h = dt / substeps
        h2, h6 = 0.5 * h, h / 6.0
        phi, theta, psi, p, q, r, alpha, b = x
        for i in range(substeps):
            if staged:                             # forcing at t, t + h/2 and t + h of this substep
                ap, aq, ar = cp, cq, cr
                (bp, bq, br), (cp, cq, cr) = Fs[2 * i + 1], Fs[2 * i + 2]
            k1 = f(phi, theta, p, q, r, alpha, b, ap, aq, ar)
            k2 = f(phi + h2 * k1[0], theta + h2 * k1[1], p + h2 * k1[3], q + h2 * k1[4], r + h2 * k1[5],
                   alpha + h2 * k1[6], b + h2 * k1[7], bp, bq, br)
            k3 = f(phi + h2 * k2[0], theta + h2 * k2[1], p + h2 * k2[3], q + h2 * k2[4], r + h2 * k2[5],
                   alpha + h2 * k2[6], b + h2 * k2[7], bp, bq, br)
            k4 = f(phi + h * k3[0], theta + h * k3[1], p + h * k3[3], q + h * k3[4], r + h * k3[5],
                   alpha + h * k3[6], b + h * k3[7], cp, cq, cr)
            phi += h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            theta += h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            psi += h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            p += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            q += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            r += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            alpha += h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            b += h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
        return [phi, theta, psi, p, q, r, alpha, b]
    return step
