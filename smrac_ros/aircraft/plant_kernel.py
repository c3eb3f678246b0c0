"""The batch's hot loops, compiled: the plant's RK4 (N airframes through one control period), the 3x3
solves of the law and sigma_min(B_hat), member by member.

In numpy the plant was 40 % of a batch of 1,000 members: each of its right-hand side's ~70
operations is a pass over N temporaries with a fixed cost per call, and its 4 sines and cosines
(64 a step) cost 10 ns an element. Compiled (numba, no fast-math), each member's RK4 runs in
registers, with the sines and cosines of ``_sincos``: fdlibm's kernel polynomials after a
Cody-Waite reduction by pi/2, within an ulp or two of libm. The arithmetic is
``model._scalar_rhs`` and ``model._float_rk4`` operation for operation, in the same order, so a
member's state is ``AircraftPlant.step``'s to round-off (a test holds the batch to
``run_sampled`` to 1e-9, and ``_sincos`` to ``math.sin``/``math.cos``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from smrac_ros.aircraft import model as ac

# the truth derivatives the right-hand side reads, in the order of the coefficient rows
COEFFICIENTS = ("lb", "lq", "lr", "lba", "lra", "lp", "i1", "mba", "mbq", "i2", "mad", "nb", "nr", "np", "npa",
                "i3", "nq", "za", "yb")
assert set(COEFFICIENTS) <= set(ac.DERIVATIVES)

# fdlibm (k_sin.c, k_cos.c, e_rem_pio2.c)
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_1T = 1.57079632673412561417e+00, 6.07710050650619224932e-11


@njit(cache=True, nogil=True, inline="always")
def _sincos(x):
    """(sin x, cos x) for |x| < 1e5 (an attitude angle): reduce by pi/2, then fdlibm's kernels."""
    k = np.floor(x * _INVPIO2 + 0.5)
    r = (x - k * _PIO2_1) - k * _PIO2_1T
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    q = int(k) & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


@njit(cache=True, nogil=True, inline="always")
def _f(c, m, a0, sa0, ca0, gV, c0, phi, theta, p, q, r, alpha, b, fp, fq, fr):
    """``model._scalar_rhs``'s f for member m (c: coefficient rows in the order of COEFFICIENTS)."""
    da = alpha - a0
    sf, cf = _sincos(phi)
    st, ct = _sincos(theta)
    G = gV * (ct * cf - c0)
    w = q * sf + r * cf
    return (p + w * st / ct, q * cf - r * sf, w / ct,
            c[0, m] * b + c[1, m] * q + c[2, m] * r + (c[3, m] * b + c[4, m] * r) * da + c[5, m] * p
            - c[6, m] * q * r + fp,
            c[7, m] * da + c[8, m] * q + c[9, m] * p * r - c[10, m] * p * b + c[10, m] * G + fq,
            c[11, m] * b + c[12, m] * r + c[13, m] * p + c[14, m] * p * da - c[15, m] * p * q + c[16, m] * q + fr,
            q - p * b + c[17, m] * da + G,
            c[18, m] * b + p * (sa0 + da) - r * ca0 + gV * ct * sf)


@njit(cache=True, nogil=True)
def rk4_period(x, F, c, alpha0, sa0, ca0, gV, c0, h, substeps, alive):
    """x (N, 8) after ``substeps`` RK4 steps of h, with the forcing F (2 substeps + 1, 3, N) at the stage times.

    A member that is not ``alive`` keeps its state. The stage scheme of ``model._float_rk4``
    with ``stage_u``: k1 at t, k2 and k3 at t + h/2, k4 at t + h of each substep.
    """
    n = x.shape[0]
    out = x.copy()
    h2, h6 = 0.5 * h, h / 6.0
    for m in range(n):
        if not alive[m]:
            continue
        a0, s0, k0, g, cc = alpha0[m], sa0[m], ca0[m], gV[m], c0[m]
        phi, theta, psi, p, q, r, al, b = x[m, 0], x[m, 1], x[m, 2], x[m, 3], x[m, 4], x[m, 5], x[m, 6], x[m, 7]
        for i in range(substeps):
            j = 2 * i
            k1 = _f(c, m, a0, s0, k0, g, cc, phi, theta, p, q, r, al, b, F[j, 0, m], F[j, 1, m], F[j, 2, m])
            k2 = _f(c, m, a0, s0, k0, g, cc, phi + h2 * k1[0], theta + h2 * k1[1], p + h2 * k1[3], q + h2 * k1[4],
                    r + h2 * k1[5], al + h2 * k1[6], b + h2 * k1[7], F[j + 1, 0, m], F[j + 1, 1, m], F[j + 1, 2, m])
            k3 = _f(c, m, a0, s0, k0, g, cc, phi + h2 * k2[0], theta + h2 * k2[1], p + h2 * k2[3], q + h2 * k2[4],
                    r + h2 * k2[5], al + h2 * k2[6], b + h2 * k2[7], F[j + 1, 0, m], F[j + 1, 1, m], F[j + 1, 2, m])
            k4 = _f(c, m, a0, s0, k0, g, cc, phi + h * k3[0], theta + h * k3[1], p + h * k3[3], q + h * k3[4],
                    r + h * k3[5], al + h * k3[6], b + h * k3[7], F[j + 2, 0, m], F[j + 2, 1, m], F[j + 2, 2, m])
            phi += h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            theta += h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            psi += h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            p += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            q += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            r += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            al += h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            b += h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
        out[m, 0], out[m, 1], out[m, 2], out[m, 3] = phi, theta, psi, p
        out[m, 4], out[m, 5], out[m, 6], out[m, 7] = q, r, al, b
    return out


@njit(cache=True)
def sincos_array(x):
    """``_sincos`` over an array (for the test that holds it to libm)."""
    s, c = np.empty_like(x), np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = _sincos(x[i])
    return s, c


def coefficient_rows(truth: dict) -> np.ndarray:
    """(len(COEFFICIENTS), N) contiguous rows from the per-member truth arrays."""
    return np.ascontiguousarray(np.stack([np.asarray(truth[k], dtype=float) for k in COEFFICIENTS]))
