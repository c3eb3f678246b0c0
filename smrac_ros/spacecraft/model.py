"""The rigid spacecraft as a member of the class (Eqs. 1-2).

    sigma' = J(sigma) omega                      (MRPs, ``smrac_ros.spacecraft.mrp``)
    omega' = I^-1 (-omega x I omega + u + d)      (rigid hub, body torque u [N m])

so, with the six products of omega as the regressor, g(omega) = [w1^2, w2^2, w3^2, w1 w2, w1 w3,
w2 w3], the gyroscopic term is A g with A = -I^-1 C(I) (C the coefficients of omega x I omega in
those products), and B = I^-1. A seventh, constant column of g (``BIAS``) carries d: A's last
column is then I^-1 d, which the law learns like any other entry (the aircraft's lesson: a
disturbance the regressor cannot hold sets the final error). H = 0 for the hub.

With three balanced reaction wheels (``wheels``; Basilisk's ``BalancedWheels``, whose hub inertia I
includes the wheels) and u the body torque they put on the hub (u = -G_s u_s, u_s the motor
torques), I_RW omega' = -omega x (I omega + G_s J_s Omega) + u + d with I_RW = I - J_s G_s G_s^T:
A = -I_RW^-1 C(I), B = I_RW^-1, H = -I_RW^-1 omega x (G_s J_s Omega) and eta = the wheel speeds
Omega (Schaub and Junkins' balanced-wheel equations; Basilisk's agree with them to 2e-14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from smrac_ros.core import StructuredModel
from smrac_ros.core.model import LawTerms, MemberModels
from smrac_ros.spacecraft import batch_kernel, mrp

PRODUCT_LABELS = ("w1^2", "w2^2", "w3^2", "w1w2", "w1w3", "w2w3")
REGRESSOR_LABELS = PRODUCT_LABELS + ("1",)
BIAS = 1.0                      # the constant column of g: A's last column is then I^-1 d [rad/s^2]
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@dataclass(frozen=True)
class Wheels:
    """Three reaction wheels, balanced (Basilisk's ``BalancedWheels``), spin axes the columns of G_s.

    Their mass properties are in the hub's inertia (a balanced wheel adds none of its own).
    """

    G_s: np.ndarray = field(default_factory=lambda: np.eye(3))   # (3, 3) spin axes in B
    J_s: float = 0.1                 # spin-axis inertia of each wheel [kg m^2]
    torque_max: float = 0.2          # motor torque limit [N m] (an HR16's)
    speed_max: float = 6000.0 * 2 * math.pi / 60       # [rad/s]

    def motor_torques(self, u, Omega) -> np.ndarray:
        """The motor torques u_s for the body torque ``u`` asked of the wheels (u = -G_s u_s): within
        the torque limit, and none that would spin a wheel at its speed limit further."""
        u_s = np.clip(-np.linalg.solve(self.G_s, np.asarray(u, dtype=float)), -self.torque_max, self.torque_max)
        return np.where((np.abs(Omega) >= self.speed_max) & (np.sign(u_s) == np.sign(Omega)), 0.0, u_s)


@dataclass(frozen=True)
class SpacecraftParams:
    """What a model of the craft knows: its inertia, its torque limits and its wheels (or none)."""

    inertia: np.ndarray               # (3, 3) I [kg m^2], symmetric positive definite
    torque_max: np.ndarray            # (3,) |u_i| limit [N m]
    wheels: Optional[Wheels] = None

    @property
    def body_torque_limit(self) -> np.ndarray:
        """(3,) the body torque the actuators can give per axis [N m]: the torquer's, or the wheels'
        (each axis the sum of the wheels' limits along it)."""
        if self.wheels is None:
            return np.asarray(self.torque_max, dtype=float)
        return np.abs(self.wheels.G_s).sum(axis=1) * self.wheels.torque_max


def regressor(omega) -> np.ndarray:
    """g(omega): the six products and the constant column (``REGRESSOR_LABELS``)."""
    w1, w2, w3 = omega
    return np.array([w1 * w1, w2 * w2, w3 * w3, w1 * w2, w1 * w3, w2 * w3, BIAS])


def gyroscopic_coefficients(I) -> np.ndarray:
    """C (3, 6) with omega x I omega = C products(omega), exact (the map is quadratic in omega)."""
    I = np.asarray(I, dtype=float)
    q = lambda w: mrp.cross(w, I @ w)                  # noqa: E731
    e = np.eye(3)
    C = np.zeros((3, 6))
    for j, (a, b) in enumerate(_PAIRS):
        C[:, j] = q(e[a]) if a == b else q(e[a] + e[b]) - q(e[a]) - q(e[b])
    return C


def rate_inertia(I, wheels: Optional[Wheels] = None) -> np.ndarray:
    """The inertia omega' sees: I, or with wheels I_RW = I - J_s G_s G_s^T."""
    I = np.asarray(I, dtype=float)
    return I if wheels is None else I - wheels.J_s * wheels.G_s @ wheels.G_s.T


def a_matrix(I, d_torque=None, wheels: Optional[Wheels] = None) -> np.ndarray:
    """A (3, 7) = ``[-I_RW^-1 C(I) | I_RW^-1 d / BIAS]``: the class's A for ``regressor``."""
    I_inv = np.linalg.inv(rate_inertia(I, wheels))
    d = np.zeros(3) if d_torque is None else np.asarray(d_torque, dtype=float)
    return np.column_stack([-I_inv @ gyroscopic_coefficients(I), I_inv @ d / BIAS])


def b_matrix(I, wheels: Optional[Wheels] = None) -> np.ndarray:
    """B = I_RW^-1 (3, 3): omega' per N m of body torque."""
    return np.linalg.inv(rate_inertia(I, wheels))


def wheel_H(I, wheels: Wheels, omega, Omega) -> np.ndarray:
    """H of the balanced wheels: -I_RW^-1 omega x (G_s J_s Omega) (their gyroscopic coupling)."""
    h_w = wheels.G_s @ (wheels.J_s * np.asarray(Omega, dtype=float))
    return -np.linalg.solve(rate_inertia(I, wheels), mrp.cross(omega, h_w))


def structured_model(params: SpacecraftParams) -> StructuredModel:
    """The known structure: MRP kinematics (analytic J^-1 and J'), g, and H (wheels, or zero)."""
    if params.wheels is None:
        H = lambda sigma, omega, eta: np.zeros(3)     # noqa: E731
    else:
        I, wheels = params.inertia, params.wheels
        H = lambda sigma, omega, eta: wheel_H(I, wheels, omega, eta)      # noqa: E731
    model = StructuredModel(mrp.J, lambda sigma, omega, eta: regressor(omega), H, J_dot=mrp.J_dot, J_inv=mrp.J_inv,
                            stack=SpacecraftModels.of)
    model.craft = params
    return model


def omega_dot(I, omega, torque, d_torque=None, wheels: Optional[Wheels] = None, Omega=None) -> np.ndarray:
    """omega' = I_RW^-1 (-omega x (I omega + G_s J_s Omega) + u + d): the truth a plant integrates."""
    I = np.asarray(I, dtype=float)
    h = I @ omega
    if wheels is not None:
        h = h + wheels.G_s @ (wheels.J_s * np.asarray(Omega, dtype=float))
    rhs = -np.cross(omega, h) + torque
    if d_torque is not None:
        rhs = rhs + d_torque
    return np.linalg.solve(rate_inertia(I, wheels), rhs)


def is_physical_inertia(I) -> bool:
    """Symmetric positive definite, and its principal moments satisfy the triangle inequality."""
    I = np.asarray(I, dtype=float)
    if not np.allclose(I, I.T, rtol=0, atol=1e-9 * np.abs(I).max()):
        return False
    m = np.linalg.eigvalsh(I)
    return bool(m.min() > 0 and m[2] <= m[0] + m[1] + 1e-12 * m[2])


def perturbed_inertia(I, fraction: float, seed: int) -> np.ndarray:
    """The true inertia of a member: the principal moments of ``I`` each off by fraction U(-1, 1),
    the principal axes turned by up to fraction x 30 deg about a random axis (which makes products
    of inertia the nominal model lacks: about 50 kg m^2 at 30 % for 900 / 800 / 600). Draws that
    break the triangle inequality of a rigid body are drawn again, from the same generator."""
    I = np.asarray(I, dtype=float)
    rng = np.random.default_rng([int(seed), 0x5C])      # a stream of its own (not the aircraft's draws)
    m, V = np.linalg.eigh(I)
    for _ in range(1000):
        moments = m * (1.0 + fraction * rng.uniform(-1.0, 1.0, 3))
        axis = rng.normal(size=3)
        angle = fraction * math.radians(30.0) * rng.uniform(-1.0, 1.0)
        R = mrp.dcm(mrp.from_axis_angle(axis / np.linalg.norm(axis) * angle)).T
        out = R @ V @ np.diag(moments) @ V.T @ R.T
        out = 0.5 * (out + out.T)
        if is_physical_inertia(out):
            return out
    raise ValueError(f"perturbation.fraction: {fraction} draws no physical inertia around {I.tolist()}")


class SpacecraftModels:
    """N craft's structured models (``model.structured_model``) over a leading member axis: MRP kinematics,
    the regressor and, with wheels, their H."""

    def __init__(self, params) -> None:
        self.params = list(params)
        wheels = self.params[0].wheels
        self._wheels = wheels
        if wheels is not None:
            self._I_rw = np.stack([rate_inertia(P.inertia, P.wheels) for P in self.params])
            self._hw = np.stack([P.wheels.G_s * P.wheels.J_s for P in self.params])       # G_s J_s per member

    @classmethod
    def of(cls, models):
        """The batched form of ``models`` (each ``model.structured_model``'s); member by member when some
        have wheels and some not."""
        params = [m.craft for m in models]
        if len({P.wheels is None for P in params}) > 1:
            return MemberModels(models)
        return cls(params)

    def _H(self, omega, eta):
        if self._wheels is None:
            return np.zeros_like(omega)
        h_w = np.einsum("nij,nj->ni", self._hw, eta)
        return -np.linalg.solve(self._I_rw, mrp.cross_rows(omega, h_w)[..., None])[..., 0]

    def law_terms(self, sigma, omega, eta, sigma_r, omega_r) -> LawTerms:
        return LawTerms(*batch_kernel.law_terms(sigma, omega, sigma_r, omega_r, BIAS), self._H(omega, eta))

    def keep(self, rows) -> "SpacecraftModels":
        return SpacecraftModels([self.params[i] for i in rows])


def regressor_rows(omega) -> np.ndarray:
    """``model.regressor`` of every row."""
    w1, w2, w3 = omega[:, 0], omega[:, 1], omega[:, 2]
    return np.stack([w1 * w1, w2 * w2, w3 * w3, w1 * w2, w1 * w3, w2 * w3, np.full(len(omega), BIAS)], -1)
