"""The batch's per-step work beside the plant and the law, compiled: a metrics batch's accumulators, the
actuators' stages, and the airframes' structured terms (``law_terms``, what the law takes of the model).

In numpy each of these is tens of passes over (N, ...) temporaries a control step, each pass with a
fixed cost. At N = 1,000 that cost, not the arithmetic, was most of a batch (a metrics batch of
dynamic inversion: 3.3 s for its accumulators, 3.0 s for the actuators, 2.5 s for the command of a
19.6-s run of 2,001 steps). Member by member in registers it is a few percent. The arithmetic is
the numpy version's, element for element: ``batched.AircraftMetrics.add`` keeps the fields of ``record_metrics``,
``law_terms`` is ``model.structured_model``'s callables
(tests hold the batch to ``run_sampled`` to 1e-9 for every law). The law itself is the core's,
``smrac_ros.core.law_kernels``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_DEG = 180.0 / np.pi           # numpy's rad2deg factor
_ERROR_COLUMNS = (0, 1, 2, 3, 4, 5, 12, 13)   # the reference entries of the 8 state errors (sampled.errors_deg)


@njit(cache=True, nogil=True)
def _np_max(a, b):
    """np.maximum (NaN propagates)."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@njit(cache=True, nogil=True)
def _np_min(a, b):
    """np.minimum (NaN propagates)."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@njit(cache=True, nogil=True)
def _np_fmax(a, b):
    """np.fmax (NaN ignored)."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


@njit(cache=True, nogil=True)
def accumulate_step(alive, k, t, x, ref, A_hat, B_hat, diag, phase_ends, stride, trace, peak, sumsq, final,
                    count, sat, dead_zone, sigma_min, A_norm, fault_time, after_peak, last_time, last_peak,
                    B_true, B_err, B_norm):
    """One control step of every alive member into the metrics accumulators (in place).

    ``phase_ends`` (N, 4) are the times at which the phases level_in, roll_in, turn and roll_out
    end; the last phase (level_out) runs to the end and index 5 of ``peak``, ``sumsq``, ``final``
    and ``count`` is the whole run. ``diag`` is the batch's diagnostics row: 4 the dead zone,
    6-8 the saturations, 9 sigma_min(B_hat).
    """
    n = x.shape[0]
    e = np.empty(8)
    for m in range(n):
        if not alive[m]:
            continue
        for j in range(8):
            e[j] = (x[m, j] - ref[m, _ERROR_COLUMNS[j]]) * _DEG
        if k % stride == 0:
            for j in range(3):
                trace[m, k // stride, j] = abs(e[j])
        phase = 4
        for p in range(4):
            if t < phase_ends[m, p]:
                phase = p
                break
        for p in (phase, 5):
            for j in range(8):
                peak[m, p, j] = _np_max(peak[m, p, j], abs(e[j]))
                sumsq[m, p, j] += e[j] ** 2
                final[m, p, j] = e[j]
            count[m, p] += 1
        for j in range(3):
            if diag[m, 6 + j] > 0.5:
                sat[m, j] += 1
        if diag[m, 4] > 0.5:
            dead_zone[m] += 1
        sigma_min[m] = _np_min(sigma_min[m], diag[m, 9])
        a2 = 0.0
        b2 = 0.0
        d2 = 0.0
        for i in range(A_hat.shape[1]):
            for j in range(A_hat.shape[2]):
                a2 += A_hat[m, i, j] ** 2
        for i in range(3):
            for j in range(3):
                b2 += B_hat[m, i, j] ** 2
                d2 += (B_hat[m, i, j] - B_true[m, i, j]) ** 2
        A_norm[m] = _np_max(A_norm[m], math.sqrt(a2))
        att = _np_max(_np_max(abs(e[0]), abs(e[1])), abs(e[2]))
        if t >= fault_time[m]:
            after_peak[m] = _np_fmax(after_peak[m], att)
        if t >= last_time[m]:
            last_peak[m] = _np_fmax(last_peak[m], att)
        if k == 0:
            B_err[m, 0] = math.sqrt(d2)
        B_err[m, 1] = math.sqrt(d2)
        B_norm[m] = _np_max(B_norm[m], math.sqrt(b2))


@njit(cache=True, nogil=True)
def accumulate_surfaces(alive, before, after, dt, rate_limit, rate_sumsq, rate_count, on_limit):
    """The surfaces' motion over one step into the surface-rate accumulators (in place)."""
    for m in range(before.shape[0]):
        if not alive[m]:
            continue
        for j in range(3):
            rate = (after[m, j] - before[m, j]) / dt
            rate_sumsq[m, j] += rate ** 2
            if abs(rate) >= rate_limit[m, j]:
                on_limit[m, j] += 1
        rate_count[m] += 1


@njit(cache=True, nogil=True)
def _euler_rows(S, w, m, Jm, Jd, sd):
    """Row m of J(S) (``model.euler_J``), S' = J w and J' along it (``model.euler_J_dot``), in place."""
    sf, cf = math.sin(S[m, 0]), math.cos(S[m, 0])
    st, ct, tn = math.sin(S[m, 1]), math.cos(S[m, 1]), math.tan(S[m, 1])
    Jm[m, 0, 0], Jm[m, 0, 1], Jm[m, 0, 2] = 1.0, sf * tn, cf * tn
    Jm[m, 1, 1], Jm[m, 1, 2] = cf, -sf
    Jm[m, 2, 1], Jm[m, 2, 2] = sf / ct, cf / ct
    for i in range(3):
        sd[m, i] = Jm[m, i, 0] * w[m, 0] + Jm[m, i, 1] * w[m, 1] + Jm[m, i, 2] * w[m, 2]
    tt, sec2 = st / ct, 1.0 / (ct * ct)
    fd, td = sd[m, 0], sd[m, 1]
    Jd[m, 0, 1], Jd[m, 0, 2] = cf * tt * fd + sf * sec2 * td, -sf * tt * fd + cf * sec2 * td
    Jd[m, 1, 1], Jd[m, 1, 2] = -sf * fd, -cf * fd
    Jd[m, 2, 1], Jd[m, 2, 2] = cf / ct * fd + sf * st * sec2 * td, -sf / ct * fd + cf * st * sec2 * td


@njit(cache=True, nogil=True)
def law_terms(sigma, omega, eta, sigma_r, omega_r, i1, i2, i3, alpha0, gV, c0):
    """``StructuredModel.law_terms`` of N airframes at once: J, J^-1, J_r, J', J_r', sigma', sigma_r', g and H
    in ``model.euler_J``'s, ``euler_J_inv``'s, ``euler_J_dot``'s, ``make_regressor``'s and ``make_H``'s
    arithmetic, member by member (the nominal i1, i2, i3, alpha0, g/V and cos(theta0) per member)."""
    N = sigma.shape[0]
    J, J_inv, J_r = np.zeros((N, 3, 3)), np.zeros((N, 3, 3)), np.zeros((N, 3, 3))
    J_dot, J_r_dot = np.zeros((N, 3, 3)), np.zeros((N, 3, 3))
    sigma_dot, sigma_r_dot = np.empty((N, 3)), np.empty((N, 3))
    g, H = np.empty((N, 10)), np.empty((N, 3))
    for m in range(N):
        _euler_rows(sigma, omega, m, J, J_dot, sigma_dot)
        _euler_rows(sigma_r, omega_r, m, J_r, J_r_dot, sigma_r_dot)
        sf, cf = math.sin(sigma[m, 0]), math.cos(sigma[m, 0])
        st, ct = math.sin(sigma[m, 1]), math.cos(sigma[m, 1])
        J_inv[m, 0, 0], J_inv[m, 0, 2] = 1.0, -st
        J_inv[m, 1, 1], J_inv[m, 1, 2] = cf, sf * ct
        J_inv[m, 2, 1], J_inv[m, 2, 2] = -sf, cf * ct
        p, q, r = omega[m, 0], omega[m, 1], omega[m, 2]
        da, b = eta[m, 0] - alpha0[m], eta[m, 1]
        G = gV[m] * (math.cos(sigma[m, 1]) * math.cos(sigma[m, 0]) - c0[m])
        g[m, 0], g[m, 1], g[m, 2], g[m, 3], g[m, 4] = b, q, r, b * da, r * da
        g[m, 5], g[m, 6], g[m, 7], g[m, 8], g[m, 9] = p, da, p * b, G, p * da
        H[m, 0], H[m, 1], H[m, 2] = -i1[m] * q * r, i2[m] * p * r, -i3[m] * p * q
    return J, J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, g, H
