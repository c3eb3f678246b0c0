"""Modified Rodrigues parameters (MRPs): the spacecraft's sigma, in Schaub and Junkins' conventions.

sigma = e tan(Phi / 4) for a rotation of principal angle Phi about the unit axis e. The DCM [BN]
(components in N -> components in B) is ``dcm(sigma)``; the kinematics are
sigma' = J(sigma) omega with J = B(sigma) / 4 and B(sigma) = (1 - s^2) I + 2 [sigma x] +
2 sigma sigma^T (the class's Eq. 1, as Basilisk integrates it). ``shadow(sigma)`` =
-sigma / s^2 (s = the norm of sigma) is the other MRP of the same attitude; every sigma this package stores is the
one with s <= 1 (Basilisk switches after each integration step, and so does our plant).
"""

from __future__ import annotations

import math

import numpy as np


def tilde(v) -> np.ndarray:
    """[v x], the cross-product matrix: tilde(a) @ b == cross(a, b)."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a, b) -> np.ndarray:
    """a x b for 3-vectors (numpy.cross costs ten times as much per call at this size)."""
    a1, a2, a3 = a
    b1, b2, b3 = b
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])


def b_matrix(sigma) -> np.ndarray:
    """B(sigma) = (1 - s^2) I + 2 [sigma x] + 2 sigma sigma^T (so sigma' = B omega / 4)."""
    x, y, z = (float(v) for v in sigma)
    c = 1.0 - (x * x + y * y + z * z)
    return np.array([[c + 2 * x * x, 2 * (x * y - z), 2 * (x * z + y)],
                     [2 * (x * y + z), c + 2 * y * y, 2 * (y * z - x)],
                     [2 * (x * z - y), 2 * (y * z + x), c + 2 * z * z]])


def J(sigma) -> np.ndarray:
    """J(sigma) of Eq. (1): sigma' = J(sigma) omega."""
    return 0.25 * b_matrix(sigma)


def J_inv(sigma) -> np.ndarray:
    """J^-1 = 4 B^T / (1 + s^2)^2 (B^T B = (1 + s^2)^2 I): J is invertible for every sigma."""
    s = np.asarray(sigma, dtype=float)
    return (4.0 / (1.0 + float(s @ s)) ** 2) * b_matrix(s).T


def J_dot(sigma, sigma_dot) -> np.ndarray:
    """dJ/dt along sigma_dot: (-2 s.s' I + 2 [s' x] + 2 (s' s^T + s s'^T)) / 4."""
    x, y, z = (float(v) for v in sigma)
    a, b, c = (float(v) for v in sigma_dot)
    d = -(x * a + y * b + z * c)
    # (-2 s.s' I + 2 [s' x] + 2 (s' s^T + s s'^T)) / 4, entry by entry
    return 0.5 * np.array([[d + 2 * a * x, -c + a * y + x * b, b + a * z + x * c],
                           [c + b * x + y * a, d + 2 * b * y, -a + b * z + y * c],
                           [-b + c * x + z * a, a + c * y + z * b, d + 2 * c * z]])


def shadow(sigma) -> np.ndarray:
    """The shadow MRP ``-sigma / abs(sigma)^2`` (the same attitude)."""
    s = np.asarray(sigma, dtype=float)
    return -s / float(s @ s)


def short_set(sigma) -> np.ndarray:
    """sigma, or its shadow when ``abs(sigma) > 1`` (the set every stored sigma is in)."""
    s = np.asarray(sigma, dtype=float)
    return shadow(s) if float(s @ s) > 1.0 else s


def nearest_set(sigma, sigma_ref) -> np.ndarray:
    """sigma or its shadow, whichever is nearer ``sigma_ref``: the law's error s = sigma - sigma_r
    is then small whenever the attitudes are close, on either side of a set switch."""
    s = np.asarray(sigma, dtype=float)
    n2 = float(s @ s)
    if n2 < 1e-12:
        return s
    sh = -s / n2
    r = np.asarray(sigma_ref, dtype=float)
    return sh if float((sh - r) @ (sh - r)) < float((s - r) @ (s - r)) else s


def dcm(sigma) -> np.ndarray:
    """[BN] of sigma_BN: I + (8 [s x]^2 - 4 (1 - s^2) [s x]) / (1 + s^2)^2."""
    s = np.asarray(sigma, dtype=float)
    s2 = float(s @ s)
    t = tilde(s)
    return np.eye(3) + (8.0 * t @ t - 4.0 * (1.0 - s2) * t) / (1.0 + s2) ** 2


def from_dcm(C) -> np.ndarray:
    """sigma with ``abs(sigma) <= 1`` of the DCM ``C`` (Shepperd's method for the quaternion, then
    sigma = beta_vec / (1 + beta_0) with beta_0 >= 0)."""
    C = np.asarray(C, dtype=float)
    tr = np.trace(C)
    b2 = np.array([(1.0 + tr) / 4.0, (1.0 + 2 * C[0, 0] - tr) / 4.0, (1.0 + 2 * C[1, 1] - tr) / 4.0,
                   (1.0 + 2 * C[2, 2] - tr) / 4.0])
    i = int(np.argmax(b2))
    b = np.empty(4)
    b[i] = math.sqrt(b2[i])
    if i == 0:
        b[1], b[2], b[3] = (C[1, 2] - C[2, 1]) / (4 * b[0]), (C[2, 0] - C[0, 2]) / (4 * b[0]), (C[0, 1] - C[1, 0]) / (4 * b[0])
    elif i == 1:
        b[0], b[2], b[3] = (C[1, 2] - C[2, 1]) / (4 * b[1]), (C[0, 1] + C[1, 0]) / (4 * b[1]), (C[2, 0] + C[0, 2]) / (4 * b[1])
    elif i == 2:
        b[0], b[1], b[3] = (C[2, 0] - C[0, 2]) / (4 * b[2]), (C[0, 1] + C[1, 0]) / (4 * b[2]), (C[1, 2] + C[2, 1]) / (4 * b[2])
    else:
        b[0], b[1], b[2] = (C[0, 1] - C[1, 0]) / (4 * b[3]), (C[2, 0] + C[0, 2]) / (4 * b[3]), (C[1, 2] + C[2, 1]) / (4 * b[3])
    if b[0] < 0.0:
        b = -b
    return b[1:] / (1.0 + b[0])


def from_axis_angle(rotation_vector) -> np.ndarray:
    """sigma = e tan(Phi / 4) of the rotation vector Phi e [rad] (short set for Phi <= 180 deg)."""
    v = np.asarray(rotation_vector, dtype=float)
    phi = float(np.linalg.norm(v))
    return np.zeros(3) if phi == 0.0 else short_set(v / phi * math.tan(phi / 4.0))


def relative(sigma_BN, sigma_RN) -> np.ndarray:
    """sigma_BR, the attitude of B relative to R, ``abs(sigma_BR) <= 1`` ([BR] = [BN][RN]^T).

    Schaub and Junkins' MRP subtraction, ((1 - r^2) b - (1 - b^2) r + 2 b x r) / (1 + r^2 b^2 + 2 r.b)
    with b = sigma_BN, r = sigma_RN; where its denominator vanishes (B and R 180 deg apart in these
    sets) it goes through the DCMs instead.
    """
    b, r = np.asarray(sigma_BN, dtype=float), np.asarray(sigma_RN, dtype=float)
    b2, r2, rb = float(b @ b), float(r @ r), float(r @ b)
    den = 1.0 + r2 * b2 + 2.0 * rb
    if abs(den) < 1e-6:
        return from_dcm(dcm(b) @ dcm(r).T)
    return short_set(((1.0 - r2) * b - (1.0 - b2) * r + 2.0 * cross(b, r)) / den)


def principal_angle(sigma) -> float:
    """Phi = 4 atan ``abs(sigma)`` [rad] (in [0, pi] for the short set)."""
    return 4.0 * math.atan(float(np.linalg.norm(sigma)))


def error_angle(sigma_BN, sigma_RN) -> float:
    """The attitude error: the principal angle of B relative to R [rad], whichever set either is in."""
    return principal_angle(relative(sigma_BN, sigma_RN))


# -- the same over a leading member axis (N, 3): a campaign's batch ---------------------------------------
def b_matrix_rows(sigma) -> np.ndarray:
    """:func:`b_matrix` of every row of ``sigma`` (N, 3): (N, 3, 3), entry for entry."""
    x, y, z = sigma[:, 0], sigma[:, 1], sigma[:, 2]
    c = 1.0 - (x * x + y * y + z * z)
    out = np.empty((len(sigma), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = c + 2 * x * x, 2 * (x * y - z), 2 * (x * z + y)
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2] = 2 * (x * y + z), c + 2 * y * y, 2 * (y * z - x)
    out[:, 2, 0], out[:, 2, 1], out[:, 2, 2] = 2 * (x * z - y), 2 * (y * z + x), c + 2 * z * z
    return out


def J_rows(sigma) -> np.ndarray:
    """:func:`J` of every row."""
    return 0.25 * b_matrix_rows(sigma)


def cross_rows(a, b) -> np.ndarray:
    """:func:`cross` of every row."""
    out = np.empty(a.shape)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def short_set_rows(sigma) -> np.ndarray:
    """:func:`short_set` of every row."""
    s2 = np.einsum("ni,ni->n", sigma, sigma)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((s2 > 1.0)[:, None], -sigma / s2[:, None], sigma)
