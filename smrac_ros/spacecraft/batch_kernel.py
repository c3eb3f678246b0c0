"""The spacecraft's per-step work in a batch, compiled: the MRP terms the law takes of N craft
(``model.SpacecraftModels``) and the RK4 of N rigid hubs (``batch.SpacecraftPlants``).

In numpy each is tens of passes over (N, 3, 3) temporaries a step, each with a fixed cost; member by member
in registers it is a few percent of that. The arithmetic is ``mrp``'s and ``plant.SpacecraftPlant``'s, entry
for entry (tests hold a batch to the loop to 1e-9).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _b_matrix(s0, s1, s2, out):
    """``mrp.b_matrix`` of (s0, s1, s2) into ``out`` (3, 3)."""
    c = 1.0 - (s0 * s0 + s1 * s1 + s2 * s2)
    out[0, 0], out[0, 1], out[0, 2] = c + 2 * s0 * s0, 2 * (s0 * s1 - s2), 2 * (s0 * s2 + s1)
    out[1, 0], out[1, 1], out[1, 2] = 2 * (s0 * s1 + s2), c + 2 * s1 * s1, 2 * (s1 * s2 - s0)
    out[2, 0], out[2, 1], out[2, 2] = 2 * (s0 * s2 - s1), 2 * (s1 * s2 + s0), c + 2 * s2 * s2


@njit(cache=True, nogil=True)
def _j_dot(x, y, z, a, b, c, out):
    """``mrp.J_dot`` of sigma (x, y, z) along sigma' (a, b, c) into ``out``."""
    d = -(x * a + y * b + z * c)
    out[0, 0], out[0, 1], out[0, 2] = 0.5 * (d + 2 * a * x), 0.5 * (-c + a * y + x * b), 0.5 * (b + a * z + x * c)
    out[1, 0], out[1, 1], out[1, 2] = 0.5 * (c + b * x + y * a), 0.5 * (d + 2 * b * y), 0.5 * (-a + b * z + y * c)
    out[2, 0], out[2, 1], out[2, 2] = 0.5 * (-b + c * x + z * a), 0.5 * (a + c * y + z * b), 0.5 * (d + 2 * c * z)


@njit(cache=True, nogil=True)
def _kinematics(S, W, Jm, Jd, out, Bm):
    """J(S), S' = J W and J' along it, of one member, into Jm, out and Jd (Bm: scratch)."""
    _b_matrix(S[0], S[1], S[2], Bm)
    for i in range(3):
        for j in range(3):
            Jm[i, j] = 0.25 * Bm[i, j]
    for i in range(3):
        out[i] = Jm[i, 0] * W[0] + Jm[i, 1] * W[1] + Jm[i, 2] * W[2]
    _j_dot(S[0], S[1], S[2], out[0], out[1], out[2], Jd)


@njit(cache=True, nogil=True)
def law_terms(sigma, omega, sigma_r, omega_r, bias):
    """J, J^-1, J_r, J', J_r', sigma', sigma_r' and g of N craft (MRP kinematics, the regressor's six products
    and its constant ``bias``); H is the caller's (zero for the hub)."""
    N = sigma.shape[0]
    J, J_inv, J_r = np.empty((N, 3, 3)), np.empty((N, 3, 3)), np.empty((N, 3, 3))
    J_dot, J_r_dot = np.empty((N, 3, 3)), np.empty((N, 3, 3))
    sd, srd, g = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 7))
    Bm = np.empty((3, 3))
    for m in range(N):
        _kinematics(sigma[m], omega[m], J[m], J_dot[m], sd[m], Bm)
        _kinematics(sigma_r[m], omega_r[m], J_r[m], J_r_dot[m], srd[m], Bm)
        s0, s1, s2 = sigma[m, 0], sigma[m, 1], sigma[m, 2]
        _b_matrix(s0, s1, s2, Bm)
        k = 4.0 / (1.0 + (s0 * s0 + s1 * s1 + s2 * s2)) ** 2
        for i in range(3):
            for j in range(3):
                J_inv[m, i, j] = k * Bm[j, i]
        w1, w2, w3 = omega[m, 0], omega[m, 1], omega[m, 2]
        g[m, 0], g[m, 1], g[m, 2], g[m, 3], g[m, 4], g[m, 5], g[m, 6] = (w1 * w1, w2 * w2, w3 * w3, w1 * w2,
                                                                        w1 * w3, w2 * w3, bias)
    return J, J_inv, J_r, J_dot, J_r_dot, sd, srd, g


@njit(cache=True, nogil=True)
def _hub_f(s, w, torque, I, I_inv, d, ds, dw):
    """sigma' = J(sigma) omega and omega' = I^-1 (torque + d - omega x I omega) of one hub."""
    h0 = I[0, 0] * w[0] + I[0, 1] * w[1] + I[0, 2] * w[2]
    h1 = I[1, 0] * w[0] + I[1, 1] * w[1] + I[1, 2] * w[2]
    h2 = I[2, 0] * w[0] + I[2, 1] * w[1] + I[2, 2] * w[2]
    r0 = torque[0] + d[0] - (w[1] * h2 - w[2] * h1)
    r1 = torque[1] + d[1] - (w[2] * h0 - w[0] * h2)
    r2 = torque[2] + d[2] - (w[0] * h1 - w[1] * h0)
    for i in range(3):
        dw[i] = I_inv[i, 0] * r0 + I_inv[i, 1] * r1 + I_inv[i, 2] * r2
    c = 1.0 - (s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    x, y, z = s[0], s[1], s[2]
    ds[0] = 0.25 * ((c + 2 * x * x) * w[0] + 2 * (x * y - z) * w[1] + 2 * (x * z + y) * w[2])
    ds[1] = 0.25 * (2 * (x * y + z) * w[0] + (c + 2 * y * y) * w[1] + 2 * (y * z - x) * w[2])
    ds[2] = 0.25 * (2 * (x * z - y) * w[0] + 2 * (y * z + x) * w[1] + (c + 2 * z * z) * w[2])


@njit(cache=True, nogil=True)
def rk4_hubs(x, u, I, I_inv, d, torque_max, h, substeps):
    """One control period of N rigid hubs with the commands ``u`` held (``SpacecraftPlant.step`` without wheels):
    ``(x, applied)``, sigma switched to the short set after every RK4 step."""
    N = x.shape[0]
    out = np.empty_like(x)
    applied = np.empty((N, 3))
    torque = np.empty(3)
    s, w = np.empty(3), np.empty(3)
    st, wt = np.empty(3), np.empty(3)
    k = np.empty((4, 2, 3))
    for m in range(N):
        for i in range(3):
            v = u[m, i]
            lim = torque_max[m, i]
            if v < -lim:
                v = -lim
            if v > lim:
                v = lim
            torque[i] = v
            applied[m, i] = v
            s[i], w[i] = x[m, i], x[m, 3 + i]
        for _ in range(substeps):
            _hub_f(s, w, torque, I[m], I_inv[m], d[m], k[0, 0], k[0, 1])
            for q, a in ((1, 0.5), (2, 0.5), (3, 1.0)):
                for i in range(3):
                    st[i] = s[i] + a * h * k[q - 1, 0, i]
                    wt[i] = w[i] + a * h * k[q - 1, 1, i]
                _hub_f(st, wt, torque, I[m], I_inv[m], d[m], k[q, 0], k[q, 1])
            for i in range(3):
                s[i] = s[i] + h / 6.0 * (k[0, 0, i] + 2 * k[1, 0, i] + 2 * k[2, 0, i] + k[3, 0, i])
                w[i] = w[i] + h / 6.0 * (k[0, 1, i] + 2 * k[1, 1, i] + 2 * k[2, 1, i] + k[3, 1, i])
            n2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
            if n2 > 1.0:                                      # mrp.short_set
                for i in range(3):
                    s[i] = -s[i] / n2
        for i in range(3):
            out[m, i], out[m, 3 + i] = s[i], w[i]
    return out, applied


@njit(cache=True, nogil=True)
def error_angles(b, r):
    """``mrp.error_angle`` of every row: the principal angle of B relative to R [rad]; NaN where the MRP
    subtraction's denominator vanishes (the caller takes those through the DCMs)."""
    N = b.shape[0]
    out = np.empty(N)
    for m in range(N):
        b0, b1, b2 = b[m, 0], b[m, 1], b[m, 2]
        r0, r1, r2 = r[m, 0], r[m, 1], r[m, 2]
        bb, rr, rb = b0 * b0 + b1 * b1 + b2 * b2, r0 * r0 + r1 * r1 + r2 * r2, r0 * b0 + r1 * b1 + r2 * b2
        den = 1.0 + rr * bb + 2.0 * rb
        if abs(den) < 1e-6:
            out[m] = np.nan
            continue
        c0, c1, c2 = b1 * r2 - b2 * r1, b2 * r0 - b0 * r2, b0 * r1 - b1 * r0
        s0 = ((1.0 - rr) * b0 - (1.0 - bb) * r0 + 2.0 * c0) / den
        s1 = ((1.0 - rr) * b1 - (1.0 - bb) * r1 + 2.0 * c1) / den
        s2 = ((1.0 - rr) * b2 - (1.0 - bb) * r2 + 2.0 * c2) / den
        n2 = s0 * s0 + s1 * s1 + s2 * s2
        if n2 > 1.0:                                          # mrp.short_set: the shadow's norm is 1 / norm
            n2 = 1.0 / n2
        out[m] = 4.0 * np.arctan(np.sqrt(n2))
    return out


@njit(cache=True, nogil=True)
def nearest_sets(sigma, sigma_ref):
    """``mrp.nearest_set`` of every row."""
    N = sigma.shape[0]
    out = sigma.copy()
    for m in range(N):
        s0, s1, s2 = sigma[m, 0], sigma[m, 1], sigma[m, 2]
        n2 = s0 * s0 + s1 * s1 + s2 * s2
        if n2 < 1e-12:
            continue
        h0, h1, h2 = -s0 / n2, -s1 / n2, -s2 / n2
        r0, r1, r2 = sigma_ref[m, 0], sigma_ref[m, 1], sigma_ref[m, 2]
        d_h = (h0 - r0) ** 2 + (h1 - r1) ** 2 + (h2 - r2) ** 2
        d_s = (s0 - r0) ** 2 + (s1 - r1) ** 2 + (s2 - r2) ** 2
        if d_h < d_s:
            out[m, 0], out[m, 1], out[m, 2] = h0, h1, h2
    return out
