"""The SMRAC law's arithmetic over a leading member axis, compiled (the law's own kernels).

:class:`smrac_ros.core.law.SmracLaw` evaluates the user's callables (J, g, H and their kin) and hands
their values here; these loops do the rest of Eqs. (5)-(25), (32) member by member in registers. One
member is the batch of one: ``run_sampled``, the nodes and a campaign's batch all come through here.
In numpy each step would be some forty passes over (N, ...) temporaries, each with a fixed cost that
a single member pays in full (about 60 us a step at n = 3 against 4 us here).

The 3 x 3 solve is the adjugate of ``law._solve3``, operation for operation; larger systems take
LAPACK's (``np.linalg.solve``, which raises ``LinAlgError`` on a singular B_hat).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _solve(B, r, out):
    """out = B^-1 r (the adjugate for 3 x 3, in ``law._solve3``'s order; LAPACK otherwise)."""
    n = r.shape[0]
    if n == 3:
        a, b, c = B[0, 0], B[0, 1], B[0, 2]
        d, e, f = B[1, 0], B[1, 1], B[1, 2]
        g, h, i = B[2, 0], B[2, 1], B[2, 2]
        A0, A1, A2 = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * A0 + b * A1 + c * A2
        if det != 0.0:
            x0, x1, x2 = r[0], r[1], r[2]
            q = 1.0 / det
            out[0] = (A0 * x0 + (c * h - b * i) * x1 + (b * f - c * e) * x2) * q
            out[1] = (A1 * x0 + (a * i - c * g) * x1 + (c * d - a * f) * x2) * q
            out[2] = (A2 * x0 + (b * g - a * h) * x1 + (a * e - b * d) * x2) * q
            return
    for i in range(n):
        if not np.isfinite(r[i]):          # a non-finite input: the caller names it (LAPACK would refuse)
            out[:] = np.nan
            return
    out[:] = np.linalg.solve(B, r)


@njit(cache=True, nogil=True)
def _outer_row(m, J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, s, omega, omega_r, omega_r_dot, Am, lam, y,
               s_dot, v, nu):
    """Member m's y = s' + lambda s (Eqs. 5-6) into y[m], and nu = J^-1 (A_m y + sigma_r'' - lambda s' - J' omega)
    (``law.desired_acceleration``) into ``nu`` (s_dot and v: scratch)."""
    n = omega.shape[1]
    for i in range(n):
        s_dot[i] = sigma_dot[m, i] - sigma_r_dot[m, i]                           # Eq. (5)
        y[m, i] = s_dot[i] + lam[m] * s[m, i]
    for i in range(n):
        a = 0.0
        for j in range(n):
            a += Am[m, i, j] * y[m, j]
        b = 0.0
        for j in range(n):
            b += J_r[m, i, j] * omega_r_dot[m, j]
        c = 0.0
        for j in range(n):
            c += J_r_dot[m, i, j] * omega_r[m, j]
        d = 0.0
        for j in range(n):
            d += J_dot[m, i, j] * omega[m, j]
        v[i] = a + b + c - lam[m] * s_dot[i] - d
    for i in range(n):
        a = 0.0
        for j in range(n):
            a += J_inv[m, i, j] * v[j]
        nu[i] = a


@njit(cache=True, nogil=True)
def outer_loop(J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, s, omega, omega_r, omega_r_dot, Am, lam):
    """SMRAC's outer loop for every member: ``(y, nu)``, nu the desired acceleration with y' = A_m y
    (``law.desired_acceleration``), what the class's other laws invert."""
    N, n = omega.shape
    y = np.empty((N, n))
    nu = np.empty((N, n))
    s_dot = np.empty(n)
    v = np.empty(n)
    for m in range(N):
        _outer_row(m, J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, s, omega, omega_r, omega_r_dot, Am, lam,
                   y, s_dot, v, nu[m])
    return y, nu


@njit(cache=True, nogil=True)
def solve_rows(B, r):
    """B[m]^-1 r[m] of every member (the law's solve)."""
    N, n = r.shape
    out = np.empty((N, n))
    x = np.empty(n)
    for m in range(N):
        _solve(B[m], r[m], x)
        out[m] = x
    return out


@njit(cache=True, nogil=True)
def command(J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, s, omega, omega_r, omega_r_dot, H, g,
            Am, lam, A_hat, B_hat, A_0, B_0, M, use_M, filter_gain, u_ad, lo, hi):
    """Eq. (17) for every member: ``(u, y, u_ad_next, saturated)``.

    y = s' + lambda s (Eqs. 5-6), psi = J^-1 (A_m y + sigma_r'' - lambda s' - J' omega) - H (Eqs. 8, 13 folded,
    ``SmracController.command``), u = B_hat^-1 (psi - A_hat g), low-pass filtered about the initial
    estimates' command where ``filter_gain`` > 0, clipped to [lo, hi].
    """
    N, n = omega.shape
    p = g.shape[1]
    u = np.empty((N, n))
    y = np.empty((N, n))
    u_ad_next = u_ad.copy()
    saturated = np.zeros((N, n), dtype=np.bool_)
    s_dot = np.empty(n)
    v = np.empty(n)
    nu = np.empty(n)
    rhs = np.empty(n)
    rhs0 = np.empty(n)
    x = np.empty(n)
    x0 = np.empty(n)
    for m in range(N):
        _outer_row(m, J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, s, omega, omega_r, omega_r_dot, Am, lam,
                   y, s_dot, v, nu)
        for i in range(n):
            psi = nu[i] - H[m, i]                                                # Eqs. (8), (13)
            a = 0.0
            for j in range(p):
                a += A_hat[m, i, j] * g[m, j]
            rhs[i] = psi - a
            if filter_gain[m] > 0.0:
                a0 = 0.0
                for j in range(p):
                    a0 += A_0[m, i, j] * g[m, j]
                rhs0[i] = psi - a0
        if use_M[m]:                                                             # M = B_hat^-1 propagated
            for i in range(n):
                a = 0.0
                for j in range(n):
                    a += M[m, i, j] * rhs[j]
                x[i] = a
        else:
            _solve(B_hat[m], rhs, x)
        if filter_gain[m] > 0.0:                                                 # u = u_0 + C(z)[u - u_0]
            _solve(B_0[m], rhs0, x0)
            fg = filter_gain[m]
            for i in range(n):
                u_ad_next[m, i] = u_ad[m, i] + fg * ((x[i] - x0[i]) - u_ad[m, i])
                x[i] = x0[i] + u_ad_next[m, i]
        for i in range(n):
            w = x[i]
            if w < lo[m, i]:
                w = lo[m, i]
            if w > hi[m, i]:
                w = hi[m, i]
            saturated[m, i] = w != x[i]
            u[m, i] = w
    return u, y, u_ad_next, saturated


@njit(cache=True, nogil=True)
def rates(J, y, e_h, g, u, applied, A_hat, B_hat, A_0, B_0, P, Gamma1, Gamma2, half_nu, dead_zone, use_dead_zone,
          adapt, e_mod, kappa, A_mask, B_mask, hedge):
    """Eqs. (21)-(22) with leakage (24)-(25), the dead zone (32), e-mod, normalisation, masks and the hedge:
    ``(A_dot, B_dot, dead_zone_active)``.

    The law adapts on y (y~ = y - e_h with the hedge) with the regressor u (the applied positions with the
    hedge); see ``SmracController``.
    """
    N, n = y.shape
    p = g.shape[1]
    A_dot = np.zeros((N, n, p))
    B_dot = np.zeros((N, n, n))
    dz_active = np.zeros(N, dtype=np.bool_)
    y_eff = np.empty(n)
    Py = np.empty(n)
    z = np.empty(n)
    for m in range(N):
        if not adapt[m]:
            continue
        reg = applied[m] if hedge[m] else u[m]
        inside = True
        for i in range(n):
            yi = y[m, i] - e_h[m, i] if hedge[m] else y[m, i]
            if use_dead_zone[m]:                                                 # Eq. (32)
                w = dead_zone[m, i]
                c = yi
                if c < -w:
                    c = -w
                if c > w:
                    c = w
                yi = yi - c
                if yi != 0.0:
                    inside = False
            y_eff[i] = yi
        dz_active[m] = use_dead_zone[m] and inside
        for i in range(n):
            a = 0.0
            for j in range(n):
                a += P[m, i, j] * y_eff[j]
            Py[i] = a
        for i in range(n):                                                       # J^T P pi(y)
            a = 0.0
            for j in range(n):
                a += Py[j] * J[m, j, i]
            z[i] = a
        if kappa[m] != 0.0:
            gg = 0.0
            for j in range(p):
                gg += g[m, j] * g[m, j]
            uu = 0.0
            for j in range(n):
                uu += reg[j] * reg[j]
            norm = 1.0 + kappa[m] * (gg + uu)
            for i in range(n):
                z[i] = z[i] / norm
        leak = 0.0
        if e_mod[m] != 0.0:
            yy = 0.0
            for i in range(n):
                yy += y_eff[i] * y_eff[i]
            leak = e_mod[m] * np.sqrt(yy)
        for i in range(n):
            a = 0.0
            b = 0.0
            for j in range(n):
                a += Gamma1[m, i, j] * z[j]
            for j in range(n):
                b += Gamma2[m, i, j] * z[j]
            for j in range(p):                                                   # Eq. (21), (24)
                r = a * g[m, j]
                if half_nu[m] != 0.0:
                    r -= half_nu[m] * A_hat[m, i, j]
                if leak != 0.0:
                    r -= leak * (A_hat[m, i, j] - A_0[m, i, j])
                A_dot[m, i, j] = r * A_mask[m, i, j]
            for j in range(n):                                                   # Eq. (22), (25)
                r = b * reg[j]
                if half_nu[m] != 0.0:
                    r -= half_nu[m] * B_hat[m, i, j]
                if leak != 0.0:
                    r -= leak * (B_hat[m, i, j] - B_0[m, i, j])
                B_dot[m, i, j] = r * B_mask[m, i, j]
    return A_dot, B_dot, dz_active


@njit(cache=True, nogil=True)
def hedge_step(e_h, Am, J, B_hat, u, applied, hedge, dt):
    """e_h' = A_m e_h + J B_hat (delta - u), one Euler step for the hedged members (``SmracController``)."""
    N, n = e_h.shape
    out = e_h.copy()
    Bd = np.empty(n)
    for m in range(N):
        if not hedge[m]:
            continue
        for i in range(n):
            a = 0.0
            for j in range(n):
                a += B_hat[m, i, j] * (applied[m, j] - u[m, j])
            Bd[i] = a
        for i in range(n):
            a = 0.0
            for j in range(n):
                a += Am[m, i, j] * e_h[m, j]
            b = 0.0
            for j in range(n):
                b += J[m, i, j] * Bd[j]
            out[m, i] = e_h[m, i] + dt * (a + b)
    return out


@njit(cache=True, nogil=True)
def euler_box(A_hat, B_hat, A_dot, B_dot, dt, has_box, A_lo, A_hi, B_lo, B_hi):
    """One Euler step of the estimates, each boxed member clipped to its box: ``(A_new, B_new, boxed)``."""
    N = A_hat.shape[0]
    A_new = A_hat + dt * A_dot
    B_new = B_hat + dt * B_dot
    boxed = np.zeros(N, dtype=np.bool_)
    for m in range(N):
        if not has_box[m]:
            continue
        for M_new, lo, hi in ((A_new, A_lo, A_hi), (B_new, B_lo, B_hi)):
            for i in range(M_new.shape[1]):
                for j in range(M_new.shape[2]):
                    w = M_new[m, i, j]
                    c = w
                    if c < lo[m, i, j]:
                        c = lo[m, i, j]
                    if c > hi[m, i, j]:
                        c = hi[m, i, j]
                    if c != w:
                        boxed[m] = True
                        M_new[m, i, j] = c
    return A_new, B_new, boxed


@njit(cache=True, nogil=True)
def rls_rows_step(theta, P, mask, phi, target, forgetting, trace_cap, learn):
    """One recursive-least-squares step of every row of every member with ``learn[m]``, in place
    (``composite.FilteredRls``).

    theta (N, rows, q), P (N, rows, q, q), mask (N, rows, q) the structure, phi (N, q) the regressor,
    target (N, rows), forgetting (N,), trace_cap (N, rows). Row i regresses target[i] on phi * mask[i]:
    the gain from P before the step, P deflated and divided by the forgetting factor, symmetrised, then
    scaled down to its trace cap. Only a row's free entries are visited: ``rls_prior`` gives the others
    zero covariance, which no step changes, and a zero regressor entry.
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
                if mask[m, i, j] != 0.0:
                    free[nf] = j
                    nf += 1
            if nf == 0:
                continue                       # a row the structure fixes whole: nothing to fit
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
            # scaled only above its cap (a row whose prior is zero keeps a zero covariance, 0 / 0 otherwise)
            scale = trace_cap[m, i] / trace if trace > trace_cap[m, i] else 1.0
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


@njit(cache=True, nogil=True)
def sigma_min3_rows(B):
    """Smallest singular value of each (N, 3, 3) matrix: ``law._sigma_min3``, operation for operation
    (abs(det B) over the largest singular value of adj(B), from the closed-form largest eigenvalue of
    adj(B)^T adj(B))."""
    N = B.shape[0]
    out = np.empty(N)
    for k in range(N):
        a, b, c = B[k, 0, 0], B[k, 0, 1], B[k, 0, 2]
        d, e, f = B[k, 1, 0], B[k, 1, 1], B[k, 1, 2]
        g, h, i = B[k, 2, 0], B[k, 2, 1], B[k, 2, 2]
        A0, A1, A2 = e * i - f * h, f * g - d * i, d * h - e * g
        m00, m01, m02 = A0, c * h - b * i, b * f - c * e
        m10, m11, m12 = A1, a * i - c * g, c * d - a * f
        m20, m21, m22 = A2, b * g - a * h, a * e - b * d
        det = a * A0 + b * A1 + c * A2
        if det == 0.0:
            out[k] = 0.0
            continue
        c00, c11, c22 = m00 * m00 + m10 * m10 + m20 * m20, m01 * m01 + m11 * m11 + m21 * m21, m02 * m02 + m12 * m12 + m22 * m22
        c01, c02, c12 = m00 * m01 + m10 * m11 + m20 * m21, m00 * m02 + m10 * m12 + m20 * m22, m01 * m02 + m11 * m12 + m21 * m22
        q = (c00 + c11 + c22) / 3.0
        p2 = (c00 - q) ** 2 + (c11 - q) ** 2 + (c22 - q) ** 2 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)
        if p2 <= 1e-30 * q * q:
            lam_max = q
        else:
            p = np.sqrt(p2 / 6.0)
            b00, b11, b22, b01, b02, b12 = (c00 - q) / p, (c11 - q) / p, (c22 - q) / p, c01 / p, c02 / p, c12 / p
            r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
            lam_max = q + 2.0 * p * np.cos(np.arccos(min(1.0, max(-1.0, r))) / 3.0)
        out[k] = abs(det) / np.sqrt(lam_max)
    return out
