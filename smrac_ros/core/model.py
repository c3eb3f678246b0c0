"""The structured class of the paper (Eqs. 1-2).

    sigma_dot = J(sigma) omega                                   (1)
    omega_dot = A g(sigma, omega, eta) + B u + H(sigma, omega, eta) + d   (2)

``eta`` carries measured states that are neither sigma nor omega (a system's own, such as
air-data angles). The paper writes g(sigma, omega) and H(sigma, omega); we pass eta explicitly
so that the functions stay pure.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

ArrayFn = Callable[..., np.ndarray]

# 4th-order central difference step for the directional derivative of J; truncation
# O(h^4) ~ 1e-12 and round-off O(eps/h) ~ 1e-13 for J of order one.
_FD_STEP = 1e-3


class StructuredModel:
    """Known structure of a system in the class of Eqs. (1)-(2).

    Parameters
    ----------
    J : callable
        ``J(sigma) -> (n, n)`` kinematic matrix of Eq. (1); must be invertible along the motion.
    g : callable
        ``g(sigma, omega, eta) -> (p,)`` regressor of the uncertain dynamics.
    H : callable
        ``H(sigma, omega, eta) -> (n,)`` known nonlinear terms (e.g. inertial coupling).
    J_dot : callable, optional
        ``J_dot(sigma, sigma_dot) -> (n, n)`` time derivative of J along sigma_dot. When omitted
        it is computed from ``J`` by a 4th-order directional finite difference (about 1e-10
        accurate for smooth J of order one).
    J_inv : callable, optional
        ``J_inv(sigma) -> (n, n)``; an analytic inverse saves a matrix inversion per step.
    stack : callable, optional
        ``stack(models) -> batched model``: the system's vectorised form of N members' models (an
        object with ``law_terms`` and ``keep`` over a leading member axis, as :class:`MemberModels`),
        which a batch of members takes instead of evaluating them one by one.
    """

    def __init__(
        self,
        J: ArrayFn,
        g: ArrayFn,
        H: ArrayFn,
        J_dot: Optional[ArrayFn] = None,
        J_inv: Optional[ArrayFn] = None,
        stack: Optional[Callable] = None,
    ) -> None:
        for name, fn in (("J", J), ("g", g), ("H", H)):
            if not callable(fn):
                raise ValueError(f"{name}: must be callable, got {type(fn).__name__}")
        for name, fn in (("J_dot", J_dot), ("J_inv", J_inv)):
            if fn is not None and not callable(fn):
                raise ValueError(f"{name}: must be callable or None, got {type(fn).__name__}")
        self.J = J
        self.g = g
        self.H = H
        self._J_dot = J_dot
        self._J_inv = J_inv
        self.stack = stack

    def J_dot(self, sigma: np.ndarray, sigma_dot: np.ndarray) -> np.ndarray:
        """Time derivative of J(sigma) along ``sigma_dot``, (n, n)."""
        if self._J_dot is not None:
            return self._J_dot(sigma, sigma_dot)
        speed = float(np.linalg.norm(sigma_dot))
        if speed == 0.0:
            sig = np.asarray(sigma, dtype=float)
            return np.zeros((sig.size, sig.size))
        # Differentiate along the unit direction so the step in sigma is _FD_STEP whatever the speed.
        e = np.asarray(sigma_dot, dtype=float) * (_FD_STEP / speed)
        J = self.J
        return (
            -J(sigma + 2 * e) + 8 * J(sigma + e) - 8 * J(sigma - e) + J(sigma - 2 * e)
        ) * (speed / (12 * _FD_STEP))

    def J_inv(self, sigma: np.ndarray) -> np.ndarray:
        """Inverse of J(sigma), (n, n)."""
        if self._J_inv is not None:
            return self._J_inv(sigma)
        return np.linalg.inv(self.J(sigma))

    def law_terms(self, sigma, omega, eta, sigma_r, omega_r):
        """What the law takes of the callables for one member (1-D arrays): ``LawTerms`` of one row."""
        J, J_r = self.J(sigma), self.J(sigma_r)
        sigma_dot, sigma_r_dot = J.dot(omega), J_r.dot(omega_r)
        return LawTerms(J[None], self.J_inv(sigma)[None], J_r[None], self.J_dot(sigma, sigma_dot)[None],
                        self.J_dot(sigma_r, sigma_r_dot)[None], sigma_dot[None], sigma_r_dot[None],
                        self.g(sigma, omega, eta)[None], self.H(sigma, omega, eta)[None])

    def omega_dot(self, A, B, sigma, omega, eta, u, d=None) -> np.ndarray:
        """Right-hand side of Eq. (2) for given parameters ``A`` (n, p), ``B`` (n, n)."""
        out = A @ self.g(sigma, omega, eta) + B @ u + self.H(sigma, omega, eta)
        return out if d is None else out + d


class LawTerms:
    """The callables' values the law takes at one instant, each over a leading member axis.

    J, J_inv, J_r (J(sigma_r)), J_dot (J' along sigma'), J_r_dot: (N, n, n); sigma_dot = J omega and
    sigma_r_dot = J_r omega_r: (N, n); g: (N, p); H: (N, n).
    """

    __slots__ = ("J", "J_inv", "J_r", "J_dot", "J_r_dot", "sigma_dot", "sigma_r_dot", "g", "H")

    def __init__(self, J, J_inv, J_r, J_dot, J_r_dot, sigma_dot, sigma_r_dot, g, H) -> None:
        self.J, self.J_inv, self.J_r, self.J_dot, self.J_r_dot = J, J_inv, J_r, J_dot, J_r_dot
        self.sigma_dot, self.sigma_r_dot, self.g, self.H = sigma_dot, sigma_r_dot, g, H


class MemberModels:
    """N members' structured models evaluated member by member (``law_terms`` of each, stacked).

    What a batch of members takes when their system offers no vectorised form of its model
    (``StructuredModel.stack``); one member's own model is its batch of one.
    """

    def __init__(self, models) -> None:
        self.models = list(models)

    def law_terms(self, sigma, omega, eta, sigma_r, omega_r) -> LawTerms:
        """``LawTerms`` of every member: row i from ``models[i]`` at row i of each argument (eta may be None)."""
        rows = [m.law_terms(sigma[i], omega[i], None if eta is None else eta[i], sigma_r[i], omega_r[i])
                for i, m in enumerate(self.models)]
        if len(rows) == 1:
            return rows[0]
        return LawTerms(*(np.concatenate([getattr(r, k) for r in rows]) for k in LawTerms.__slots__))

    def dynamics(self, sigma, omega, eta):
        """(J, g, H) of every member (N, ...): what a plant of the class integrates."""
        J = np.stack([m.J(s) for m, s in zip(self.models, sigma)])
        g = np.stack([np.asarray(m.g(s, w, e), dtype=float) for m, s, w, e in zip(self.models, sigma, omega, eta)])
        H = np.stack([np.asarray(m.H(s, w, e), dtype=float) for m, s, w, e in zip(self.models, sigma, omega, eta)])
        return J, g, H

    def keep(self, rows) -> "MemberModels":
        """The models of members ``rows`` only."""
        return MemberModels([self.models[i] for i in rows])


def stack_models(models):
    """N members' models as one batched model: their system's ``stack`` when they share one, else
    :class:`MemberModels`."""
    models = list(models)
    stack = getattr(models[0], "stack", None)
    if stack is not None and all(getattr(m, "stack", None) == stack for m in models):
        return stack(models)
    return MemberModels(models)
