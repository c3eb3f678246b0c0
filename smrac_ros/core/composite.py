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

import copy
import math
from typing import Tuple

import numpy as np

from smrac_ros.core import law_kernels


def stack_rows(objects):
    """A shallow copy of ``objects[0]`` whose member-axis state joins that of all of them, in order: the arrays
    its class names in ``ROWS`` (the member first), and likewise the objects it names in ``NESTED``."""
    first = objects[0]
    out = copy.copy(first)
    for k in type(first).ROWS:
        setattr(out, k, np.concatenate([getattr(o, k) for o in objects]))
    for k in getattr(type(first), "NESTED", ()):
        setattr(out, k, stack_rows([getattr(o, k) for o in objects]))
    return out


def keep_rows(obj, rows) -> None:
    """Keep members ``rows`` of ``obj``'s member-axis state (``ROWS``, ``NESTED``) only, in place."""
    for k in type(obj).ROWS:
        setattr(obj, k, getattr(obj, k)[rows])
    for k in getattr(type(obj), "NESTED", ()):
        keep_rows(getattr(obj, k), rows)


class SecondOrderFilter:
    """omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2) per channel, discretised exactly (zero-order hold),
    for N members at once (one member: the batch of one).

    :meth:`update` takes the input held over the coming period and returns (output, its
    derivative) at the start of that period, i.e. the filtered signal and its rate up to the
    previous sample, as a sampled INDI uses them. Its state ``z`` is (N, 2, channels): rows output
    and derivative; each member starts at rest on its first input (a trimmed start).
    """

    ROWS = ("Ad", "Bd", "z", "started")

    def __init__(self, omega_n: float, zeta: float, dt: float, n: int = 3) -> None:
        from scipy.linalg import expm
        A = np.array([[0.0, 1.0], [-omega_n ** 2, -2.0 * zeta * omega_n]])
        B = np.array([[0.0], [omega_n ** 2]])
        M = expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
        self.Ad, self.Bd = M[None, :2, :2].copy(), M[None, :2, 2].copy()
        self.z = np.zeros((1, 2, n))
        self.started = np.zeros(1, dtype=bool)

    def update(self, u) -> Tuple[np.ndarray, np.ndarray]:
        """One member's update (``u`` of its channels): its (output, derivative) before it."""
        out, rate = self.update_rows(np.asarray(u, dtype=float)[None])
        return out[0], rate[0]

    def update_rows(self, u, active=None) -> Tuple[np.ndarray, np.ndarray]:
        """Every member's update (``u`` (N, channels)); only ``active`` members' when given (N bools)."""
        fresh = ~self.started if active is None else ~self.started & active
        if fresh.any():
            self.z[fresh, 0], self.z[fresh, 1] = u[fresh], 0.0
            self.started = self.started | fresh
        out, rate = self.z[:, 0].copy(), self.z[:, 1].copy()
        z = law_kernels.second_order_step(self.Ad, self.Bd, self.z, u)
        self.z = z if active is None else np.where(active[:, None, None], z, self.z)
        return out, rate


def rls_prior(theta_0: np.ndarray, mask: np.ndarray, fraction: float, floor: float, bias_sd: float) -> np.ndarray:
    """Initial covariances (n, q, q): diagonal, standard deviation ``fraction |theta_0|`` (at least
    ``floor``) on the free entries, ``bias_sd`` on the constant column (the last), 0 elsewhere."""
    sd = np.maximum(fraction * np.abs(theta_0), floor)
    sd[:, -1] = bias_sd
    sd = sd * mask
    return np.einsum("ij,jk->ijk", sd ** 2, np.eye(theta_0.shape[1]))


class FilteredRls:
    """Theta_hat = [A_hat, B_hat, d_hat] of the class from filtered measurements (see the module docstring),
    for N members at once (:meth:`stack`; one member: the batch of one).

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
    omega_dot_f is 0 there while the plant's is not). The arithmetic is the compiled
    ``law_kernels.rls_rows_step``.
    """

    covariance_cap = 10.0
    ROWS = ("theta", "mask", "P", "trace_cap", "forgetting", "warmup", "k", "theta_0", "P_0")
    NESTED = ("filter",)

    def __init__(self, A_0, B_0, A_mask, B_mask, dt: float, filter_bandwidth: float = 40.0,
                 forgetting: float = 0.995, prior_fraction: float = 0.3, prior_floor: float = 0.05,
                 bias_sd: float = 0.3, damping: float = 0.7) -> None:
        A_0, B_0 = np.asarray(A_0, float), np.asarray(B_0, float)
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting: must be in (0, 1], got {forgetting!r}")
        self.n, self.p = A_0.shape
        self.m = B_0.shape[1]
        n = self.n
        theta = np.concatenate([A_0, B_0, np.zeros((n, 1))], 1)                   # (n, q)
        mask = np.concatenate([np.asarray(A_mask, bool), np.asarray(B_mask, bool), np.ones((n, 1), bool)],
                              1).astype(float)
        P = rls_prior(theta, mask, prior_fraction, prior_floor, bias_sd)
        self.theta, self.mask, self.P = theta[None], mask[None], P[None]
        self.theta_0, self.P_0 = self.theta.copy(), self.P.copy()         # the prior, for restart
        self.trace_cap = self.covariance_cap * np.einsum("ijj->i", P)[None]
        self.forgetting = np.array([float(forgetting)])
        self.filter = SecondOrderFilter(filter_bandwidth, damping, dt, n=n + self.p + self.m + n)
        self.warmup = np.array([int(math.ceil(4.0 / (damping * filter_bandwidth * dt)))])    # ~4 time constants
        self.k = np.zeros(1, dtype=int)

    def restart(self) -> None:
        """Every member back to its prior (its known model, its initial covariance), the filter from rest."""
        self.theta, self.P = self.theta_0.copy(), self.P_0.copy()
        self.k = np.zeros_like(self.k)
        self.filter.started[:] = False

    @property
    def A_hat(self) -> np.ndarray:
        """A_hat of every member (N, n, p)."""
        return self.theta[:, :, :self.p]

    @property
    def B_hat(self) -> np.ndarray:
        return self.theta[:, :, self.p:self.p + self.m]

    @property
    def d_hat(self) -> np.ndarray:
        return self.theta[:, :, -1]

    def update(self, omega, g, H, u, active=None) -> None:
        """One sample of every member (``active`` ones only, when given): the measured rates, g and H at them,
        and the actuators' positions (held over the period), each (N, ...)."""
        n, p, m = self.n, self.p, self.m
        out, rate = self.filter.update_rows(np.concatenate([omega, g, u, H], 1), active)
        self.k = self.k + (1 if active is None else active)
        learn = self.k > self.warmup
        if active is not None:
            learn &= active
        if not learn.any():
            return
        phi = np.concatenate([out[:, n:n + p + m], np.ones((len(out), 1))], 1)
        target = rate[:, :n] - out[:, n + p + m:]
        law_kernels.rls_rows_step(self.theta, self.P, self.mask, phi, target, self.forgetting, self.trace_cap, learn)
