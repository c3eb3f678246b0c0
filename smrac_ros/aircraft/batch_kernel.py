"""The batch's per-step work beside the plant, compiled: a metrics batch's accumulators, the actuators'
stages, the law's structured terms, the incremental law's least squares and filters.

In numpy each of these is tens of passes over (N, ...) temporaries a control step, each pass with a
fixed cost. At N = 1,000 that cost, not the arithmetic, was most of a batch (a metrics batch of
dynamic inversion: 3.3 s for its accumulators, 3.0 s for the actuators, 2.5 s for the command of a
19.6-s run of 2,001 steps). Member by member in registers it is a few percent. The arithmetic is
the numpy version's, element for element: ``_Metrics.add`` keeps the fields of ``record_metrics``,
``actuator.lag_position`` gives the surfaces, ``command_terms`` is ``core.desired_acceleration``
and the aircraft's regressor, ``rls_rows_step`` is ``core.composite.rls_step`` (tests hold the
batch to ``run_sampled`` to 1e-9 for every law).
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
def _lag_position(delta0, target, bandwidth, rate, tau, decay):
    """``actuator.lag_position``, operation for operation; ``decay`` is its exp(-bandwidth tau)."""
    e0 = target - delta0
    if e0 == 0.0:
        return delta0
    knee = rate / bandwidth
    abs_e0 = abs(e0)
    if abs_e0 > knee:
        t1 = (abs_e0 - knee) / rate
        sign = 1.0 if e0 > 0 else -1.0
        if tau <= t1:
            return delta0 + sign * rate * tau
        return target - sign * knee * math.exp(-bandwidth * (tau - t1))
    return target - e0 * decay


@njit(cache=True, nogil=True)
def actuator_stages(start, target, held, bandwidth, rate, tau):
    """Surface positions (S, N, 3) at the stage times ``tau`` (S,) of one period.

    A member with ``bandwidth`` > 0 follows ``lag_position`` from ``start`` to ``target``; one with
    an instantaneous actuator holds ``held`` over the period.
    """
    n, stages = start.shape[0], tau.shape[0]
    out = np.empty((stages, n, 3))
    decay = np.empty(stages)
    for m in range(n):
        w = bandwidth[m]
        if w > 0:
            for s in range(stages):       # shared by the three surfaces off their rate limits
                decay[s] = math.exp(-w * tau[s])
        for j in range(3):
            for s in range(stages):
                out[s, m, j] = (_lag_position(start[m, j], target[m, j], w, rate[m, j], tau[s], decay[s]) if w > 0
                                else held[m, j])
    return out


@njit(cache=True, nogil=True)
def _J(sf, cf, tt, sec, p, q, r):
    """sigma' = J(sigma) omega of the 3-2-1 Euler angles (``batched._Kinematics.J``)."""
    a = q * sf + r * cf
    return p + a * tt, q * cf - r * sf, a * sec


@njit(cache=True, nogil=True)
def _J_dot(sf, cf, tt, sec, fd, td, q, r):
    """J'(sigma, sigma') omega: the time derivative of ``model.euler_J`` along sigma'."""
    sec2 = sec * sec
    return ((cf * tt * fd + sf * sec2 * td) * q + (-sf * tt * fd + cf * sec2 * td) * r,
            -sf * fd * q - cf * fd * r,
            (cf * sec * fd + sf * tt * sec * td) * q + (-sf * sec * fd + cf * tt * sec * td) * r)


@njit(cache=True, nogil=True)
def command_terms(x, sigma_r, omega_r, omega_r_dot, Am, lam, i1, i2, i3, alpha0, gV, c0):
    """The structured terms of Eq. (17) for every member: y, nu, H, psi = nu - H and g.

    y = s' + lambda s (Eq. 9's composite error, s = sigma - sigma_r); nu = J^-1 (A_m y +
    d/dt(J_r omega_r) - lambda s' - J' omega), the desired angular acceleration
    (``core.desired_acceleration``); H the nominal inertia coupling; g the regressor of the
    aircraft's A (``aircraft.model.regressor``). ``Am`` (N, 3) is diag(A_m) of each member. The
    arithmetic of ``model.euler_J`` and of ``_Batch.command`` before it was compiled, member by member.
    """
    n = x.shape[0]
    y, nu, H, psi = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    g = np.empty((n, 10))
    for m in range(n):
        phi, theta = x[m, 0], x[m, 1]
        p, q, r = x[m, 3], x[m, 4], x[m, 5]
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        tt, sec = st / ct, 1.0 / ct
        sfr, cfr = math.sin(sigma_r[m, 0]), math.cos(sigma_r[m, 0])
        str_, ctr = math.sin(sigma_r[m, 1]), math.cos(sigma_r[m, 1])
        ttr, secr = str_ / ctr, 1.0 / ctr
        pr, qr, rr = omega_r[m, 0], omega_r[m, 1], omega_r[m, 2]
        sd0, sd1, sd2 = _J(sf, cf, tt, sec, p, q, r)
        rd0, rd1, rd2 = _J(sfr, cfr, ttr, secr, pr, qr, rr)
        ja0, ja1, ja2 = _J(sfr, cfr, ttr, secr, omega_r_dot[m, 0], omega_r_dot[m, 1], omega_r_dot[m, 2])
        jr0, jr1, jr2 = _J_dot(sfr, cfr, ttr, secr, rd0, rd1, qr, rr)
        jd0, jd1, jd2 = _J_dot(sf, cf, tt, sec, sd0, sd1, q, r)
        lm = lam[m]
        s0, s1, s2 = x[m, 0] - sigma_r[m, 0], x[m, 1] - sigma_r[m, 1], x[m, 2] - sigma_r[m, 2]
        e0, e1, e2 = sd0 - rd0, sd1 - rd1, sd2 - rd2
        y0, y1, y2 = e0 + lm * s0, e1 + lm * s1, e2 + lm * s2
        v0 = Am[m, 0] * y0 + ja0 + jr0 - lm * e0 - jd0
        v1 = Am[m, 1] * y1 + ja1 + jr1 - lm * e1 - jd1
        v2 = Am[m, 2] * y2 + ja2 + jr2 - lm * e2 - jd2
        n0, n1, n2 = v0 - st * v2, cf * v1 + sf * ct * v2, -sf * v1 + cf * ct * v2       # J^-1 v
        h0, h1, h2 = -i1[m] * q * r, i2[m] * p * r, -i3[m] * p * q
        y[m, 0], y[m, 1], y[m, 2] = y0, y1, y2
        nu[m, 0], nu[m, 1], nu[m, 2] = n0, n1, n2
        H[m, 0], H[m, 1], H[m, 2] = h0, h1, h2
        psi[m, 0], psi[m, 1], psi[m, 2] = n0 - h0, n1 - h1, n2 - h2
        da, b = x[m, 6] - alpha0[m], x[m, 7]
        G = gV[m] * (ct * cf - c0[m])
        g[m, 0], g[m, 1], g[m, 2], g[m, 3], g[m, 4] = b, q, r, b * da, r * da
        g[m, 5], g[m, 6], g[m, 7], g[m, 8], g[m, 9] = p, da, p * b, G, p * da
    return y, nu, H, psi, g


@njit(cache=True, nogil=True)
def rls_rows_step(theta, P, mask, phi, target, forgetting, trace_cap, learn):
    """``core.composite.rls_step`` of every row of every member with ``learn[m]``, in place.

    theta (N, rows, q), P (N, rows, q, q), mask (rows, q) the structure, phi (N, q) the regressor,
    target (N, rows), forgetting (N,), trace_cap (N, rows). The numpy version's arithmetic: the
    gain from P before the step, P deflated and divided by the forgetting factor, symmetrised,
    then scaled down to its trace cap. Only a row's free entries are visited: ``rls_prior`` gives
    the others zero covariance, which no step changes, and a zero regressor entry.
    """
    n, rows, q = theta.shape
    free = np.empty(q, dtype=np.int64)
    x, Px, Pl = np.empty(q), np.empty(q), np.empty((q, q))     # the row's free entries, packed
    for m in range(n):
        if not learn[m]:
            continue
        lam = forgetting[m]
        for i in range(rows):
            nf = 0
            for j in range(q):
                if mask[i, j] != 0.0:
                    free[nf] = j
                    nf += 1
            fit = 0.0
            for a in range(nf):
                x[a] = phi[m, free[a]]
                fit += theta[m, i, free[a]] * x[a]
                for b in range(nf):
                    Pl[a, b] = P[m, i, free[a], free[b]]
            residual = target[m, i] - fit
            quad = 0.0
            for a in range(nf):
                s = 0.0
                for b in range(nf):
                    s += Pl[a, b] * x[b]
                Px[a] = s
                quad += x[a] * s
            denom = lam + quad
            for a in range(nf):
                theta[m, i, free[a]] += Px[a] / denom * residual
            for a in range(nf):
                ga = Px[a] / denom
                for b in range(nf):
                    Pl[a, b] = (Pl[a, b] - ga * Px[b]) / lam
            trace = 0.0
            for a in range(nf):
                trace += Pl[a, a]
                for b in range(a + 1, nf):
                    v = 0.5 * (Pl[a, b] + Pl[b, a])
                    Pl[a, b], Pl[b, a] = v, v
            scale = min(1.0, trace_cap[m, i] / trace)
            for a in range(nf):
                for b in range(nf):
                    P[m, i, free[a], free[b]] = Pl[a, b] * scale


@njit(cache=True, nogil=True)
def second_order_step(Ad, Bd, z, u):
    """z' = Ad z + Bd u of N discrete second-order filters: Ad (N, 2, 2), Bd (N, 2), z (N, 2, k), u (N, k)."""
    n, _, k = z.shape
    out = np.empty_like(z)
    for m in range(n):
        for i in range(2):
            a0, a1, b = Ad[m, i, 0], Ad[m, i, 1], Bd[m, i]
            for j in range(k):
                out[m, i, j] = a0 * z[m, 0, j] + a1 * z[m, 1, j] + b * u[m, j]
    return out
