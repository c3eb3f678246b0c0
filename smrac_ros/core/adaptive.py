"""Pieces of the adaptive laws: the continuous dead zone (Eq. 32) and the B_hat projection."""

from __future__ import annotations

import numpy as np


def dead_zone_function(y: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """Continuous dead-zone function pi(y) = y + y_dz of Eq. (32), componentwise.

    Parameters
    ----------
    y : ndarray (n,)
        Modified tracking error.
    y0 : ndarray (n,)
        Half-widths y_dz^0 >= 0; a zero width leaves that component untouched.

    Returns
    -------
    ndarray (n,)
        ``y - y0`` where ``y > y0``, ``y + y0`` where ``y < -y0``, and 0 inside the zone.

    Notes
    -----
    The paper states Eq. (32) with vector inequalities; we read them per component, which
    is the only reading that makes y_dz a function of y.
    """
    return y - np.minimum(np.maximum(y, -y0), y0)      # np.clip is ~3x slower on 3-vectors


class BHatProjection:
    r"""Parameter projection that keeps B_hat invertible (beyond the paper).

    The admissible set is the convex cone around the initial estimate B_0

    .. math:: \mathcal{S} = \{ \hat B : \lambda_{min}(\mathrm{sym}(B_0^{-1}\hat B)) \ge \epsilon \},
              \qquad 0 < \epsilon < 1 .

    On it ``x^T B_0^{-1} B_hat x >= eps |x|^2`` for every x, so B_0^{-1} B_hat, and hence B_hat,
    is invertible with ``sigma_min(B_hat) >= eps * sigma_min(B_0)``: a singular-value floor that
    follows from a convex constraint. The constraint function c(B_hat) = w^T B_0^{-1} B_hat w
    (w the unit eigenvector of the smallest eigenvalue) is concave with gradient
    N = B_0^{-T} w w^T. When c <= eps and the update points outward, Tr(N^T dB) < 0, the
    component along Gamma2 N is removed,
    ``dB <- dB - Gamma2 N Tr(N^T dB) / Tr(N^T Gamma2 N)``, so c no longer decreases. The
    Lyapunov function of Eq. (19) changes by ``-2 Tr(B~^T N) Tr(N^T dB)/Tr(N^T Gamma2 N)``,
    and because S is convex and contains the true B (the condition to check for a plant:
    lambda_min(sym(B_0^{-1} B)) >= eps), Tr(B~^T N) = c(B_hat) - w^T B_0^{-1} B w <= eps - eps = 0
    at the boundary:
    V-dot is never increased, so Eq. (20) becomes V-dot <= -y^T R y. In discrete time a step
    that lands outside S is pulled back along Gamma2 N (a few Newton steps on the concave c).
    """

    def __init__(self, B0: np.ndarray, floor: float, Gamma2: np.ndarray, mask=None) -> None:
        self.B0_inv = np.linalg.inv(B0)
        # With a structural mask the parameter space is the masked entries: project N onto it.
        self.mask = mask
        self.floor = float(floor)
        self.Gamma2 = Gamma2

    def margin(self, B_hat: np.ndarray):
        """Return ``(c, N)``: c = lambda_min(sym(B_0^-1 B_hat)) and its gradient N."""
        M = self.B0_inv @ B_hat
        eigval, eigvec = np.linalg.eigh(0.5 * (M + M.T))
        w = eigvec[:, 0]
        N = np.outer(self.B0_inv.T @ w, w)
        return float(eigval[0]), (N if self.mask is None else N * self.mask)

    def project_rate(self, B_hat: np.ndarray, B_hat_dot: np.ndarray):
        """Projected rate and a flag telling whether the projection acted."""
        c, N = self.margin(B_hat)
        if c > self.floor + 1e-9:          # interior (with a round-off margin at the boundary)
            return B_hat_dot, False
        outward = float(np.sum(N * B_hat_dot))
        if outward >= 0.0:
            return B_hat_dot, False
        G_N = self.Gamma2 @ N
        return B_hat_dot - G_N * (outward / float(np.sum(N * G_N))), True

    def pull_back(self, B_hat: np.ndarray, iterations: int = 8):
        """Return B_hat moved back into the admissible set along Gamma2 N, and a flag."""
        acted = False
        for _ in range(iterations):
            c, N = self.margin(B_hat)
            if c >= self.floor - 1e-12:
                break
            G_N = self.Gamma2 @ N
            B_hat = B_hat + G_N * ((self.floor - c) / float(np.sum(N * G_N)))
            acted = True
        return B_hat, acted
