"""Learning the class's model from what the plant measures: recursive least squares on filtered signals.

The class is omega' = A g(sigma, omega, eta) + B u + H(sigma, omega, eta) + d (Eq. 2). Passing both
sides through one linear filter F(s) (the same for every signal) keeps the equation exact for
constant A, B and d:

    (s F omega) - F H = A (F g) + B (F u) + d,

so with omega_dot_f = s F omega (the filter's derivative output), g_f = F g, u_f = F u and
H_f = F H, every column of the unknown Theta = [A, B, d] enters linearly:

    omega_dot_f - H_f = Theta phi,    phi = [g_f, u_f, 1].

:class:`FilteredRls` estimates Theta row by row (one row an axis) by recursive least squares with
exponential forgetting, on the entries the structure masks leave free. This is the prediction-error
half of a composite adaptive law (Slotine and Li; Lavretsky): unlike Eqs. (21)-(22), which adapt on
the tracking error y and stop learning once y is small, it drives Theta_hat towards the plant's
Theta wherever the signals excite it, so the estimates can be monitored. The constant column is
the class's d (and the constant part of any model error).

Beyond the paper: the paper's laws are gradient laws on y; this estimator is used by the
incremental law (``smrac_ros.systems.class_laws.ClassIncrementalSmrac``) for its B_hat.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np


class SecondOrderFilter:
    """omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2) per channel, discretised exactly (zero-order hold).

    :meth:`update` takes the input held over the coming period and returns (output, its
    derivative) at the start of that period, i.e. the filtered signal and its rate up to the
    previous sample, as a sampled INDI uses them.
    """

    def __init__(self, omega_n: float, zeta: float, dt: float, n: int = 3) -> None:
        from scipy.linalg import expm
        A = np.array([[0.0, 1.0], [-omega_n ** 2, -2.0 * zeta * omega_n]])
        B = np.array([[0.0], [omega_n ** 2]])
        M = expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
        self.Ad, self.Bd = M[:2, :2], M[:2, 2]
        self.z = np.zeros((2, n))           # rows: output, derivative; a column per channel
        self._started = False

    def update(self, u) -> Tuple[np.ndarray, np.ndarray]:
        u = np.asarray(u, dtype=float)
        if not self._started:                # start at rest on the first input (a trimmed start)
            self.z[0], self.z[1] = u, 0.0
            self._started = True
        out, rate = self.z[0].copy(), self.z[1].copy()
        self.z = self.Ad.dot(self.z) + np.outer(self.Bd, u)
        return out, rate

    def peek(self) -> Tuple[np.ndarray, np.ndarray]:
        return self.z[0].copy(), self.z[1].copy()


def rls_prior(theta_0: np.ndarray, mask: np.ndarray, fraction: float, floor: float, bias_sd: float) -> np.ndarray:
    """Initial covariances (n, q, q): diagonal, standard deviation ``fraction |theta_0|`` (at least
    ``floor``) on the free entries, ``bias_sd`` on the constant column (the last), 0 elsewhere."""
    sd = np.maximum(fraction * np.abs(theta_0), floor)
    sd[:, -1] = bias_sd
    sd = sd * mask
    return np.einsum("ij,jk->ijk", sd ** 2, np.eye(theta_0.shape[1]))


class FilteredRls:
    """Theta_hat = [A_hat, B_hat, d_hat] of the class from filtered measurements (see the module docstring).

    Parameters
    ----------
    A_0, B_0 : ndarray (n, p), (n, m)
        The known model: the estimates start there (d_hat at 0).
    A_mask, B_mask : ndarray of bool, same shapes
        The entries to learn (the structure's nonzero ones); the others stay at A_0, B_0.
    dt : float
        Sample period [s].
    filter_bandwidth : float
        omega_n of the second-order filter F(s) on every signal [rad/s].
    forgetting : float
        Exponential forgetting factor per sample, in (0, 1]: the memory is about dt / (1 - forgetting).
    prior_fraction, prior_floor : float
        The prior's standard deviation of each free entry: ``prior_fraction |Theta_0|``, at least
        ``prior_floor`` (how far the known model may be off).
    bias_sd : float
        The prior's standard deviation of d [rad/s^2].
    damping : float
        zeta of F(s).

    Notes
    -----
    Each row's covariance is held to at most ``covariance_cap`` times its initial trace, so that
    forgetting on signals that excite nothing (a steady turn) cannot wind it up; and no update is
    made over the filter's start-up transient (the filters start at rest on the first sample, so
    omega_dot_f is 0 there while the airplane's is not).
    """

    covariance_cap = 10.0

    def __init__(self, A_0, B_0, A_mask, B_mask, dt: float, filter_bandwidth: float = 40.0,
                 forgetting: float = 0.995, prior_fraction: float = 0.3, prior_floor: float = 0.05,
                 bias_sd: float = 0.3, damping: float = 0.7) -> None:
        A_0, B_0 = np.asarray(A_0, float), np.asarray(B_0, float)
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting: must be in (0, 1], got {forgetting!r}")
        self.n, self.p = A_0.shape
        self.m = B_0.shape[1]
        n = self.n
        self.theta = np.concatenate([A_0, B_0, np.zeros((n, 1))], 1)            # (n, q)
        self.mask = np.concatenate([np.asarray(A_mask, bool), np.asarray(B_mask, bool),
                                    np.ones((n, 1), bool)], 1).astype(float)
        self.P = rls_prior(self.theta, self.mask, prior_fraction, prior_floor, bias_sd)
        self.trace_cap = self.covariance_cap * np.einsum("ijj->i", self.P)
        self.forgetting = float(forgetting)
        self.filter = SecondOrderFilter(filter_bandwidth, damping, dt, n=n + self.p + self.m + n)
        self.warmup = int(math.ceil(4.0 / (damping * filter_bandwidth * dt)))    # ~4 time constants
        self.k = 0
        self.residual = np.zeros(n)          # omega_dot_f - H_f - Theta_hat phi before the last update

    @property
    def A_hat(self) -> np.ndarray:
        return self.theta[:, :self.p]

    @property
    def B_hat(self) -> np.ndarray:
        return self.theta[:, self.p:self.p + self.m]

    @property
    def d_hat(self) -> np.ndarray:
        return self.theta[:, -1]

    def update(self, omega, g, H, u) -> None:
        """One sample: the measured rates, g and H at them, and the actuators' positions (held over the period)."""
        n, p, m = self.n, self.p, self.m
        out, rate = self.filter.update(np.concatenate([omega, g, u, H]))
        self.k += 1
        if self.k <= self.warmup:
            return
        phi = np.concatenate([out[n:n + p + m], [1.0]])
        target = rate[:n] - out[n + p + m:]
        self.theta, self.P, self.residual = rls_step(self.theta, self.P, self.mask, phi, target,
                                                     self.forgetting, self.trace_cap)


def rls_step(theta, P, mask, phi, target, forgetting, trace_cap):
    """One recursive-least-squares step of every row (leading axes broadcast: (n, q) or (N, n, q)).

    Row i regresses ``target[i]`` on ``phi * mask[i]``; ``forgetting`` and ``trace_cap`` broadcast to
    the rows' shape. Returns (theta, P, residual before the step).
    """
    phi_i = mask * phi[..., None, :]                                      # (..., n, q)
    P_phi = np.einsum("...ij,...j->...i", P, phi_i)
    residual = target - np.einsum("...j,...j->...", theta, phi_i)
    lam = np.broadcast_to(forgetting, residual.shape)                   # a factor per row
    gain = P_phi / (lam + np.einsum("...j,...j->...", phi_i, P_phi))[..., None]
    theta = theta + gain * residual[..., None]
    P = (P - gain[..., :, None] * P_phi[..., None, :]) / lam[..., None, None]
    P = 0.5 * (P + np.swapaxes(P, -1, -2))                                # keep it symmetric under round-off
    trace = np.einsum("...jj->...", P)
    P = P * np.minimum(1.0, trace_cap / trace)[..., None, None]
    return theta, P, residual
