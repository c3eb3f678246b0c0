"""The spacecraft's reference: an eigenaxis slew between two orientations, then tracking of a
rotating frame (as Basilisk's attitude-guidance scenarios point at a frame that turns).

[RN](t) = C(psi(t) a) C(theta(t) e) [R0 N]:

- the slew, t in [t_s, t_s + T_s]: theta goes 0 -> Phi (the principal angle from sigma_start to
  sigma_target about their eigenaxis e) along the quintic 10 t^3 - 15 t^4 + 6 t^5 (rest to rest:
  zero rate and acceleration at both ends);
- the tracking, from t_t: the frame turns about the fixed axis a = w / norm(w) at norm(w), its rate ramped
  from 0 with the same quintic over T_r.

Each rotation is about a fixed axis, so the reference's body rate is exact: omega_r = theta' e
during the slew, psi' a during the tracking (the two phases must not overlap), and
omega_r' = theta'' e or psi'' a. sigma_r is the short-set MRP of [RN] (norm at most 1): it switches
to the shadow set where the frame passes 180 deg, and sigma_r' = J(sigma_r) omega_r holds on both
sides (the test checks it by differences away from the switch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smrac_ros.spacecraft import mrp


def _quintic(tau: float):
    """h, h', h'' of 10 t^3 - 15 t^4 + 6 t^5 on [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2),
            60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2))


def _quintic_integral(tau: float) -> float:
    """Integral of h over [0, tau] (2.5 t^4 - 3 t^5 + t^6; 0.5 at 1)."""
    tau = min(max(tau, 0.0), 1.0)
    t4 = tau ** 4
    return t4 * (2.5 - 3.0 * tau + tau * tau)


@dataclass(frozen=True)
class AttitudeSample:
    """sigma_r (short set), omega_r [rad/s] and omega_r' [rad/s^2], body components of R."""

    t: float
    sigma_r: np.ndarray
    omega_r: np.ndarray
    omega_r_dot: np.ndarray

    def as_vector(self) -> np.ndarray:
        """[sigma_r, omega_r, omega_r_dot] (9,): the layout of a record's ``ref``."""
        return np.concatenate([self.sigma_r, self.omega_r, self.omega_r_dot])


class SlewAndTrack:
    """The reference of ``spacecraft.*`` (see the module docstring).

    Parameters
    ----------
    sigma_start, sigma_target : array_like (3,)
        The orientations before and after the slew (MRPs of [RN]).
    slew_start, slew_duration : float
        [s].
    track_rate : array_like (3,)
        The rotating frame's angular velocity w [rad/s], components in R (0: hold the target).
    track_start, track_ramp : float
        When the frame starts turning, and how long its rate takes to ramp up [s].
    """

    def __init__(self, sigma_start, sigma_target, slew_start: float, slew_duration: float,
                 track_rate, track_start: float, track_ramp: float) -> None:
        if slew_duration <= 0.0 or track_ramp <= 0.0:
            raise ValueError(f"slew_duration, track_ramp: must be > 0, got {slew_duration}, {track_ramp}")
        if track_start < slew_start + slew_duration:
            raise ValueError(f"track_start: {track_start} s is inside the slew "
                             f"({slew_start} .. {slew_start + slew_duration} s)")
        self.C0 = mrp.dcm(sigma_start)
        C1 = mrp.dcm(sigma_target)
        rel = mrp.from_dcm(C1 @ self.C0.T)                 # the slew as one rotation, <= 180 deg
        self.slew_angle = mrp.principal_angle(rel)
        self.slew_axis = rel / np.linalg.norm(rel) if self.slew_angle > 0 else np.array([1.0, 0.0, 0.0])
        self.C1 = C1
        self.t_s, self.T_s = float(slew_start), float(slew_duration)
        w = np.asarray(track_rate, dtype=float)
        self.rate = float(np.linalg.norm(w))
        self.track_axis = w / self.rate if self.rate > 0 else np.array([0.0, 0.0, 1.0])
        self.t_t, self.T_r = float(track_start), float(track_ramp)

    def sample(self, t: float) -> AttitudeSample:
        """The reference at ``t``."""
        if t < self.t_t:
            h, hd, hdd = _quintic((t - self.t_s) / self.T_s)
            theta = self.slew_angle * h
            C = mrp.dcm(mrp.from_axis_angle(self.slew_axis * theta)) @ self.C0
            e = self.slew_axis
            return AttitudeSample(t, mrp.from_dcm(C), e * (self.slew_angle * hd / self.T_s),
                                  e * (self.slew_angle * hdd / self.T_s ** 2))
        tau = (t - self.t_t) / self.T_r
        h, hd, _ = _quintic(tau)
        psi = self.rate * self.T_r * (_quintic_integral(tau) + max(tau - 1.0, 0.0))
        # psi = fmod keeps the rotation vector short (from_axis_angle's set) over long tracking
        psi = math.fmod(psi, 2.0 * math.pi)
        C = mrp.dcm(mrp.from_axis_angle(self.track_axis * psi)) if psi <= math.pi else \
            mrp.dcm(mrp.from_axis_angle(self.track_axis * (psi - 2.0 * math.pi)))
        a = self.track_axis
        return AttitudeSample(t, mrp.from_dcm(C @ self.C1), a * (self.rate * h), a * (self.rate * hd / self.T_r))
