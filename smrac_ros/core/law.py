"""Error signals and the SMRAC control and adaptive laws (Eqs. 5-25, 32)."""

from __future__ import annotations

from typing import Optional

import math

import numpy as np

from smrac_ros.core.adaptive import BHatProjection, dead_zone_function
from smrac_ros.core.gains import SmracGains
from smrac_ros.core.model import StructuredModel


class ErrorSignals:
    """Error signals of one evaluation of the law (all at the same instant).

    Attributes
    ----------
    s, s_dot : position error sigma - sigma_r and its rate (Eq. 5)
    x : velocity error omega - omega_r
    y : modified error s_dot + lambda s = J (x + s_tilde)
    s_tilde, s_tilde_dot : the paper's s~ and its derivative (text after Eq. 11)
    phi : the stabilising function of Eq. (13) (``phi`` here is never the roll angle)
    psi : psi of Eq. (8), using Eq. (4): A_r g_r + B_r u_r + H_r = omega_r_dot
    J, J_inv : J(sigma) and its inverse
    g : regressor g(sigma, omega, eta)
    """

    __slots__ = ("s", "s_dot", "x", "y", "s_tilde", "s_tilde_dot", "phi", "psi", "J", "J_inv", "g")

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)


def error_signals(model: StructuredModel, lam: float, Am: np.ndarray, sigma, omega, eta,
                  sigma_r, omega_r, omega_r_dot) -> ErrorSignals:
    """Evaluate s, x, y, s_tilde, s_tilde_dot, phi and psi at one instant.

    Parameters
    ----------
    model : StructuredModel
    lam : float
        lambda of y = s_dot + lambda s.
    Am : ndarray (n, n)
        Hurwitz matrix.
    sigma, omega : ndarray (n,)
        Measured position and velocity coordinates.
    eta : ndarray or None
        Extra measured states passed to g and H.
    sigma_r, omega_r, omega_r_dot : ndarray (n,)
        Reference sample satisfying Eqs. (3)-(4).

    Returns
    -------
    ErrorSignals
    """
    J = model.J(sigma)
    J_inv = model.J_inv(sigma)
    J_r = model.J(sigma_r)
    sigma_dot = J @ omega
    sigma_r_dot = J_r @ omega_r
    J_dot = model.J_dot(sigma, sigma_dot)
    J_r_dot = model.J_dot(sigma_r, sigma_r_dot)
    s = sigma - sigma_r
    s_dot = sigma_dot - sigma_r_dot                      # Eq. (5)
    x = omega - omega_r
    y = s_dot + lam * s
    # s~ = (I - J^-1 J_r) omega_r + J^-1 (lambda s)  =  omega_r - J^-1 (J_r omega_r - lambda s)
    a = J_inv @ (sigma_r_dot - lam * s)
    s_tilde = omega_r - a
    # s~' = omega_r' - J^-1 {J_r omega_r' + J_r' omega_r - J' J^-1 [J_r omega_r - lambda s] - lambda s'}
    s_tilde_dot = omega_r_dot - J_inv @ (J_r @ omega_r_dot + J_r_dot @ omega_r - J_dot @ a - lam * s_dot)
    Am_x = Am @ x
    # Eq. (13)
    phi = J_inv @ (Am @ y - J_dot @ (x + s_tilde)) - Am_x - s_tilde_dot
    H = model.H(sigma, omega, eta)
    # psi before Eq. (8); A_r g_r + B_r u_r + H_r = omega_r_dot by Eq. (4)
    psi = omega_r_dot - H + Am_x + phi
    return ErrorSignals(s=s, s_dot=s_dot, x=x, y=y, s_tilde=s_tilde, s_tilde_dot=s_tilde_dot,
                        phi=phi, psi=psi, J=J, J_inv=J_inv, g=model.g(sigma, omega, eta))


def desired_acceleration(model: StructuredModel, Am: np.ndarray, lam: float, sigma, omega, sigma_r, omega_r,
                         omega_r_dot):
    """SMRAC's outer loop as a desired angular acceleration: (J, y, nu).

    y = s' + lambda s (Eqs. 5-6) and nu = omega' such that y' = A_m y (Eqs. 8, 13 without the
    plant's terms):

        nu = J^-1 (A_m y + sigma_r'' - lambda s' - J' omega),    sigma_r'' = J_r omega_r' + J_r' omega_r.

    SMRAC asks A_hat g + B_hat u + H = nu (so psi = nu - H); the incremental (INDI) and L1 laws
    take the same nu, so that only the inner law differs between them.
    """
    J = model.J(sigma)
    J_r = model.J(sigma_r)
    sigma_dot = J.dot(omega)
    sigma_r_dot = J_r.dot(omega_r)
    s = sigma - sigma_r
    s_dot = sigma_dot - sigma_r_dot                                  # Eq. (5)
    y = s_dot + lam * s
    v = (Am.dot(y) + J_r.dot(omega_r_dot) + model.J_dot(sigma_r, sigma_r_dot).dot(omega_r)
         - lam * s_dot - model.J_dot(sigma, sigma_dot).dot(omega))
    return J, y, model.J_inv(sigma).dot(v)


class _LawSignals:
    """What the adaptive law needs from the last ``command``: J(sigma), y and g."""

    __slots__ = ("J", "y", "g")

    def __init__(self, J, y, g):
        self.J, self.y, self.g = J, y, g


def _adjugate3(B: np.ndarray):
    """``(adj B, det B)`` of a 3 x 3 matrix in Python floats (rows of tuples; B^-1 = adj / det)."""
    (a, b, c), (d, e, f), (g, h, i) = B.tolist()
    A0, A1, A2 = e * i - f * h, f * g - d * i, d * h - e * g
    adj = ((A0, c * h - b * i, b * f - c * e),
           (A1, a * i - c * g, c * d - a * f),
           (A2, b * g - a * h, a * e - b * d))
    return adj, a * A0 + b * A1 + c * A2


def _solve3(B: np.ndarray, b: np.ndarray) -> np.ndarray:
    """B^-1 b for 3 x 3 B by the adjugate, in Python floats (numpy's solve costs ~10 us per call)."""
    adj, det = _adjugate3(B)
    if det == 0.0:
        return np.linalg.solve(B, b)          # raises LinAlgError naming the singular matrix
    x0, x1, x2 = b.tolist()
    r = 1.0 / det
    return np.array([(m0 * x0 + m1 * x1 + m2 * x2) * r for m0, m1, m2 in adj])


def _sigma_min3(B: np.ndarray) -> float:
    """Smallest singular value of a 3 x 3 matrix, in Python floats (numpy's svd: ~6 us a call).

    sigma_min = |det B| / (sigma_max sigma_mid), and sigma_max sigma_mid is the largest singular
    value of adj(B) (whose singular values are the pairwise products): the largest eigenvalue
    of adj(B)^T adj(B) by the closed-form symmetric 3 x 3 eigenvalues (trigonometric form),
    which is the well-conditioned one. So no small eigenvalue is ever taken from the closed form
    (where cancellation would ruin it), and the error stays at the svd's level, ~eps sigma_max.
    Tests hold it to numpy's svd.
    """
    adj, det = _adjugate3(B)
    if det == 0.0:
        return 0.0
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = adj
    c00, c11, c22 = m00 * m00 + m10 * m10 + m20 * m20, m01 * m01 + m11 * m11 + m21 * m21, m02 * m02 + m12 * m12 + m22 * m22
    c01, c02, c12 = m00 * m01 + m10 * m11 + m20 * m21, m00 * m02 + m10 * m12 + m20 * m22, m01 * m02 + m11 * m12 + m21 * m22
    q = (c00 + c11 + c22) / 3.0
    p2 = (c00 - q) ** 2 + (c11 - q) ** 2 + (c22 - q) ** 2 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)
    if p2 <= 1e-30 * q * q:                  # adj(B)^T adj(B) = q I
        lam_max = q
    else:
        p = math.sqrt(p2 / 6.0)
        b00, b11, b22, b01, b02, b12 = (c00 - q) / p, (c11 - q) / p, (c22 - q) / p, c01 / p, c02 / p, c12 / p
        r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
        lam_max = q + 2.0 * p * math.cos(math.acos(min(1.0, max(-1.0, r))) / 3.0)
    return abs(det) / math.sqrt(lam_max)


class SmracController:
    """The SMRAC controller: certainty-equivalence law (Eq. 17) with adaptive estimates.

    Parameters
    ----------
    model : StructuredModel
    gains : SmracGains
    A_hat : array_like (n, p)
        Initial estimate of A.
    B_hat : array_like (n, n)
        Initial estimate of B; must be invertible.
    A_mask, B_mask : array_like of bool, optional
        Entries that are adapted (the structurally nonzero ones); others keep their initial
        value. Masks need diagonal Gamma1/Gamma2, which makes masking the Gamma-metric
        projection onto the structure and keeps Eq. (20).
    u_min, u_max : array_like (n,), optional
        Control limits. The command is clipped to them, ``saturated`` flags the clipped
        components, and the adaptive law uses the clipped (applied) u.
    sample_time : float, optional
        Control period [s]; needed by the discrete low-pass filter (``gains.filter_bandwidth``).
    A_box_halfwidth : array_like (n, p), optional
        With ``gains.box_fraction``: the least half-width of each A entry's box, so that an entry
        with no nominal value (a regressor term the nominal model lacks) can still be adapted
        (``inf``: that entry is not boxed).
    B_box_halfwidth : array_like (n, n), optional
        The same for B_hat's entries.

    Notes
    -----
    With A_hat = A and B_hat = B (and adaptation off) ``command`` is the known-parameter law
    of Eq. (9).

    Options against unmodelled actuator dynamics and delay (``SmracGains``; beyond the paper,
    Theta_0 = the initial A_hat, B_hat):

    - ``hedge`` (pseudo-control hedging, Johnson and Calise, written in the error space): with
      the actuators at delta instead of the commanded u, the error dynamics of Eq. (18) read
      y' = A_m y + J [A~ g + B~ delta] + J B_hat (delta - u). The last term is known: it is what
      the actuator's shortfall does. The law keeps the hedge state e_h' = A_m e_h + J B_hat (delta - u)
      (the reference model moved by the estimated shortfall) and adapts on y~ = y - e_h with the
      regressor delta, so y~' = A_m y~ + J [A~ g + B~ delta] and Eq. (20) holds for y~ whatever the
      actuator does: the adaptation no longer learns the actuator as model error. The command
      itself still drives the real y. Needs the applied positions (``step_estimates(applied=)``).
    - ``e_mod``: ``A_hat' -= e_mod |y| (A_hat - A_0)`` (Narendra and Annaswamy's e-modification, towards
      the initial estimates rather than zero, so that it never shrinks B_hat towards singular).
    - ``normalize``: every rate divided by ``1 + kappa (|g|^2 + |u|^2)`` (normalised gradient law).
    - ``box_fraction``: after each step every adapted entry is clipped to
      ``Theta_0 +- box_fraction |Theta_0|`` (with the diagonal Gammas the masks already need, this is
      the projection in the Gamma metric, so V does not increase). An entry whose initial
      estimate is 0 stays 0, unless ``A_box_halfwidth`` gives it a half-width of its own.
    - ``filter_bandwidth``: u = u_0 + C(z)[u - u_0], u_0 the command of the initial estimates and
      C a first-order low-pass (exact discretisation at ``sample_time``): the adaptive part of the
      command gets no bandwidth beyond the filter's (the L1 idea).
    """

    def __init__(self, model: StructuredModel, gains: SmracGains, A_hat, B_hat,
                 A_mask=None, B_mask=None, u_min=None, u_max=None, sample_time=None,
                 A_box_halfwidth=None, B_box_halfwidth=None) -> None:
        if not isinstance(model, StructuredModel):
            raise ValueError(f"model: expected a StructuredModel, got {type(model).__name__}")
        if not isinstance(gains, SmracGains):
            raise ValueError(f"gains: expected SmracGains, got {type(gains).__name__}")
        n = gains.n
        self.model = model
        self.gains = gains
        A_hat = np.array(A_hat, dtype=float)
        B_hat = np.array(B_hat, dtype=float)
        if A_hat.ndim != 2 or A_hat.shape[0] != n:
            raise ValueError(f"A_hat: expected shape ({n}, p), got {A_hat.shape}")
        if B_hat.shape != (n, n):
            raise ValueError(f"B_hat: expected shape ({n}, {n}), got {B_hat.shape}")
        for name, M in (("A_hat", A_hat), ("B_hat", B_hat)):
            if not np.all(np.isfinite(M)):
                raise ValueError(f"{name}: contains non-finite values")
        if np.linalg.matrix_rank(B_hat) < n:
            raise ValueError(f"B_hat: must be invertible, got {B_hat.tolist()}")
        self.p = A_hat.shape[1]
        self.A_mask = self._mask("A_mask", A_mask, A_hat.shape, gains.Gamma1)
        self.B_mask = self._mask("B_mask", B_mask, B_hat.shape, gains.Gamma2)
        self.u_min = None if u_min is None else self._limit("u_min", u_min, n)
        self.u_max = None if u_max is None else self._limit("u_max", u_max, n)
        if self.u_min is not None and self.u_max is not None and np.any(self.u_min >= self.u_max):
            raise ValueError(f"u_min/u_max: need u_min < u_max, got {self.u_min.tolist()} / {self.u_max.tolist()}")
        self.A_hat = A_hat
        self.B_hat = B_hat
        self.A_0, self.B_0 = A_hat.copy(), B_hat.copy()
        self._box = None
        if gains.box_fraction is not None:
            f = gains.box_fraction
            half = [f * np.abs(self.A_0), f * np.abs(self.B_0)]
            for j, (name, floor) in enumerate((("A_box_halfwidth", A_box_halfwidth), ("B_box_halfwidth", B_box_halfwidth))):
                if floor is None:
                    continue
                floor = np.array(floor, dtype=float)
                shape = (A_hat, B_hat)[j].shape
                if floor.shape != shape or not np.all(floor >= 0):
                    raise ValueError(f"{name}: expected {shape} non-negative numbers, got {floor.tolist()}")
                half[j] = np.maximum(half[j], floor)
            self._box = [(M - h, M + h) for M, h in zip((self.A_0, self.B_0), half)]
        self._filter_gain = 0.0
        if gains.filter_bandwidth > 0:
            if sample_time is None or not float(sample_time) > 0:
                raise ValueError(f"sample_time: the low-pass filter (filter_bandwidth {gains.filter_bandwidth}) "
                                 f"needs the control period > 0, got {sample_time!r}")
            self._filter_gain = 1.0 - math.exp(-gains.filter_bandwidth * float(sample_time))
        self._u_ad = np.zeros(n)          # filtered adaptive part of the command (committed per step)
        self._u_ad_next = self._u_ad
        self.e_h = np.zeros(n)            # hedge state (error caused by the actuator shortfall)
        self.M = np.linalg.inv(B_hat) if gains.propagate_inverse else None
        self.projection = (BHatProjection(B_hat.copy(), gains.b_floor, gains.Gamma2, self.B_mask)
                           if gains.b_floor is not None else None)
        self.P = gains.P
        self._lam = float(gains.lam)
        self._Am = gains.Am
        self._n3 = n == 3
        self._limited = self.u_min is not None or self.u_max is not None
        self._u_lo = self.u_min if self.u_min is not None else np.full(n, -np.inf)
        self._u_hi = self.u_max if self.u_max is not None else np.full(n, np.inf)
        # Constants of the adaptive law, looked up on every step
        self._half_nu = 0.5 * gains.nu
        self._use_dead_zone = bool(np.any(gains.dead_zone > 0))
        self.last: Optional[_LawSignals] = None
        self._last_inputs = None
        self.saturated = np.zeros(n, dtype=bool)
        self.projection_active = False
        self.dead_zone_active = False
        self._shapes_checked = False

    # -- changes while running ------------------------------------------------------------
    RETUNABLE = ("adapt", "nu", "dead_zone", "Gamma1", "Gamma2")

    def retune(self, **changes) -> None:
        """Change adaptation on/off, nu, the dead zone or Gamma1/Gamma2 while running.

        The estimates (and every other state) are kept. The new gains are validated as at
        construction (``SmracGains``, diagonal Gammas with masks); on an error (``ValueError``
        naming the field) nothing changes.
        """
        unknown = sorted(set(changes) - set(self.RETUNABLE))
        if unknown:
            raise ValueError(f"{unknown[0]}: cannot be changed while running (can: {', '.join(self.RETUNABLE)})")
        new = self.gains.replaced(**changes)
        self._mask("A_mask", self.A_mask, self.A_hat.shape, new.Gamma1)
        self._mask("B_mask", self.B_mask, self.B_hat.shape, new.Gamma2)
        self.gains = new
        self._half_nu = 0.5 * new.nu
        self._use_dead_zone = bool(np.any(new.dead_zone > 0))
        if self.projection is not None:
            self.projection.Gamma2 = new.Gamma2

    def limit_inputs(self, u_min, u_max) -> None:
        """Narrow the input limits to ``u_min``, ``u_max`` (n each, inf = none) where they are tighter
        (the scenario's actuators, which the law is told of)."""
        n = len(self._u_lo)
        lo = np.maximum(self._u_lo, np.asarray(u_min, dtype=float).reshape(n))
        hi = np.minimum(self._u_hi, np.asarray(u_max, dtype=float).reshape(n))
        if np.any(lo >= hi):
            raise ValueError(f"u_min/u_max: need u_min < u_max, got {lo.tolist()} / {hi.tolist()}")
        self._u_lo, self._u_hi = lo, hi
        self.u_min, self.u_max = lo, hi
        self._limited = bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)))

    def reset_estimates(self, A_hat, B_hat) -> None:
        """Restart the adaptation from ``A_hat``, ``B_hat`` (hedge and filter states cleared)."""
        A_hat, B_hat = np.array(A_hat, dtype=float), np.array(B_hat, dtype=float)
        if A_hat.shape != self.A_hat.shape or B_hat.shape != self.B_hat.shape:
            raise ValueError(f"A_hat, B_hat: expected shapes {self.A_hat.shape}, {self.B_hat.shape}, "
                             f"got {A_hat.shape}, {B_hat.shape}")
        if not (np.all(np.isfinite(A_hat)) and np.all(np.isfinite(B_hat))) or np.linalg.matrix_rank(B_hat) < B_hat.shape[0]:
            raise ValueError("A_hat, B_hat: must be finite, and B_hat invertible")
        self.A_hat, self.B_hat = A_hat, B_hat
        if self.M is not None:
            self.M = np.linalg.inv(B_hat)
        self.e_h = np.zeros_like(self.e_h)
        self._u_ad = self._u_ad_next = np.zeros_like(self._u_ad)

    # -- construction helpers -------------------------------------------------------------
    @staticmethod
    def _mask(name, mask, shape, Gamma):
        if mask is None:
            return None
        m = np.asarray(mask, dtype=bool)
        if m.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {m.shape}")
        if np.any(Gamma != np.diag(np.diag(Gamma))):
            raise ValueError(f"{name}: masks need a diagonal Gamma (see SmracController docstring)")
        return m.astype(float)

    @staticmethod
    def _limit(name, value, n):
        arr = np.asarray(value, dtype=float)
        if arr.shape != (n,) or np.any(np.isnan(arr)):
            raise ValueError(f"{name}: expected {n} numbers, got {value!r}")
        return arr

    def _check_shapes(self, sig: ErrorSignals) -> None:
        n = self.gains.n
        if sig.J.shape != (n, n):
            raise ValueError(f"J(sigma): expected shape ({n}, {n}), got {sig.J.shape}")
        if sig.g.shape != (self.p,):
            raise ValueError(f"g(sigma, omega, eta): expected shape ({self.p},), got {sig.g.shape}")
        if sig.psi.shape != (n,):
            raise ValueError(f"H(sigma, omega, eta) or the reference: expected shape ({n},), got {sig.psi.shape}")
        self._shapes_checked = True

    @staticmethod
    def _diagnose(**inputs) -> None:
        for name, value in inputs.items():
            if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
                raise ValueError(f"{name}: contains non-finite values: {np.asarray(value).tolist()}")
        raise ValueError("SMRAC law produced non-finite values from finite inputs (J singular?)")

    # -- the law ----------------------------------------------------------------------------
    def signals(self, sigma, omega, eta, sigma_r, omega_r, omega_r_dot) -> ErrorSignals:
        """Error signals at this instant (see :func:`error_signals`)."""
        g = self.gains
        return error_signals(self.model, g.lam, g.Am, sigma, omega, eta, sigma_r, omega_r, omega_r_dot)

    def command(self, sigma, omega, eta, sigma_r, omega_r, omega_r_dot) -> np.ndarray:
        """Control u = -B_hat^-1 [A_hat g - psi] (Eq. 17), clipped to the limits if set.

        Evaluates only what the law needs, with Eq. (13) folded into psi (Eq. 8):
        x + s~ = omega - J^-1 (J_r omega_r - lambda s), so the J' terms of Eq. (13) and of s~'
        combine into J' omega, and A_m x cancels between phi and psi, leaving

            psi = J^-1 (A_m y + sigma_r'' - lambda s' - J' omega) - H,
            sigma_r'' = J_r omega_r' + J_r' omega_r.

        :func:`error_signals` keeps the term-by-term form (all of s, x, y, s~, s~', phi, psi);
        the tests hold the two to 1e-10. ``self.last`` keeps J, y and g for the adaptive law;
        :meth:`signals` gives the full set on demand.
        """
        if not self._shapes_checked:
            self._check_shapes(self.signals(sigma, omega, eta, sigma_r, omega_r, omega_r_dot))
        # ndarray.dot, not @: about half the per-call overhead on 3-vectors (the cost that dominates here)
        m = self.model
        J, y, nu = desired_acceleration(m, self._Am, self._lam, sigma, omega, sigma_r, omega_r, omega_r_dot)
        psi = nu - m.H(sigma, omega, eta)                                # Eqs. (8), (13)
        g = m.g(sigma, omega, eta)
        u = self._solve(psi - self.A_hat.dot(g))
        if self._filter_gain:
            u_0 = self._solve(psi - self.A_0.dot(g), self.B_0)
            self._u_ad_next = self._u_ad + self._filter_gain * ((u - u_0) - self._u_ad)
            u = u_0 + self._u_ad_next
        if not np.isfinite(u.sum()):
            self._diagnose(sigma=sigma, omega=omega, eta=eta, sigma_r=sigma_r, omega_r=omega_r,
                           omega_r_dot=omega_r_dot)
        if self._limited:
            u_clipped = np.minimum(np.maximum(u, self._u_lo), self._u_hi)
            self.saturated = u_clipped != u
            u = u_clipped
        self.last = _LawSignals(J, y, g)
        # estimate_rates with these very arrays reuses J, y and g (the usual call pattern)
        self._last_inputs = (sigma, omega, eta, sigma_r, omega_r)
        return u

    def _solve(self, rhs, B=None):
        """B_hat^-1 rhs (or B^-1 rhs)."""
        if B is None:
            if self.M is not None:
                return self.M.dot(rhs)
            B = self.B_hat
        if self._n3:
            return _solve3(B, rhs)
        return np.linalg.solve(B, rhs)

    def _rates(self, J, y, g, u):
        """Eqs. (21)-(22) with fixed-nu leakage (24)-(25), the dead zone (32) and the options.

        ``y`` is the error the law adapts on (y, or y~ = y - e_h with ``hedge``) and ``u`` the
        regressor (the applied command, or the actuator positions with ``hedge``).
        """
        gains = self.gains
        if not gains.adapt:
            self.dead_zone_active = False
            n = gains.n
            return np.zeros((n, self.p)), np.zeros((n, n))
        if self._use_dead_zone:
            y_eff = dead_zone_function(y, gains.dead_zone)
            self.dead_zone_active = not y_eff.any()
        else:
            y_eff = y
        z = self.P.dot(y_eff).dot(J)                            # J^T P pi(y)
        if gains.normalize:
            z = z / (1.0 + gains.normalize * (g.dot(g) + u.dot(u)))
        A_dot = gains.Gamma1.dot(z)[:, None] * g                # Eq. (21): Gamma1 J^T P y g^T
        B_dot = gains.Gamma2.dot(z)[:, None] * u                # Eq. (22): Gamma2 J^T P y u^T
        if self._half_nu:
            A_dot -= self._half_nu * self.A_hat
            B_dot -= self._half_nu * self.B_hat
        if gains.e_mod:
            leak = gains.e_mod * math.sqrt(y_eff.dot(y_eff))
            A_dot -= leak * (self.A_hat - self.A_0)
            B_dot -= leak * (self.B_hat - self.B_0)
        if self.A_mask is not None:
            A_dot *= self.A_mask
        if self.B_mask is not None:
            B_dot *= self.B_mask
        if self.projection is not None:
            B_dot, self.projection_active = self.projection.project_rate(self.B_hat, B_dot)
        return A_dot, B_dot

    def estimate_rates(self, sigma, omega, eta, sigma_r, omega_r, u):
        """Time derivatives of A_hat and B_hat (Eqs. 21-22, 24-25, 32, projection).

        Parameters
        ----------
        sigma, omega, eta, sigma_r, omega_r : as in :meth:`command`
        u : ndarray (n,)
            The control that is applied.

        Returns
        -------
        (A_hat_dot, B_hat_dot) : ndarray (n, p), ndarray (n, n)
        """
        u = np.asarray(u, dtype=float)
        last = self._last_inputs
        if (last is not None and last[0] is sigma and last[1] is omega and last[2] is eta
                and last[3] is sigma_r and last[4] is omega_r):
            return self._rates(self.last.J, self.last.y, self.last.g, u)
        J = self.model.J(sigma)
        y = J @ omega - self.model.J(sigma_r) @ omega_r + self.gains.lam * (sigma - sigma_r)
        return self._rates(J, y, self.model.g(sigma, omega, eta), u)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """Advance the estimates (and the filter and hedge states) by one forward-Euler step.

        Uses the signals of the last :meth:`command` call and the applied control ``u``. This is
        the discrete rule of the sampled-data simulator and of the controller node.

        Parameters
        ----------
        dt : float
            Step length [s].
        u : array_like (n,)
            The command sent (as :meth:`command` returned it).
        applied : array_like (n,), optional
            The actuator positions at this instant (measured): needed by ``gains.hedge``.
        """
        if self.last is None:
            raise RuntimeError("step_estimates: call command() first")
        sig = self.last
        u = np.asarray(u, dtype=float)
        self._u_ad = self._u_ad_next
        self.projection_active = False             # set again below by whichever projection acts
        if self.gains.hedge:
            if applied is None:
                raise ValueError("applied: the hedged law (gains.hedge) needs the actuator positions")
            applied = np.asarray(applied, dtype=float)
            A_dot, B_dot = self._rates(sig.J, sig.y - self.e_h, sig.g, applied)
            # e_h' = A_m e_h + J B_hat (delta - u): the error the actuator shortfall causes
            self.e_h = self.e_h + dt * (self._Am.dot(self.e_h) + sig.J.dot(self.B_hat.dot(applied - u)))
        else:
            A_dot, B_dot = self._rates(sig.J, sig.y, sig.g, u)
        A_new = self.A_hat + dt * A_dot
        B_new = self.B_hat + dt * B_dot
        boxed = False
        if self._box is not None:
            (A_lo, A_hi), (B_lo, B_hi) = self._box
            A_box, B_box = np.minimum(np.maximum(A_new, A_lo), A_hi), np.minimum(np.maximum(B_new, B_lo), B_hi)
            boxed = bool(np.any(A_box != A_new) or np.any(B_box != B_new))
            self.projection_active = self.projection_active or boxed
            A_new, B_new = A_box, B_box
        self.A_hat = A_new
        if self.projection is not None:
            B_new, pulled = self.projection.pull_back(B_new)
            self.projection_active = self.projection_active or pulled
        else:
            pulled = False
        if self.M is not None:
            # (d/dt) B_hat^-1 = -M (d/dt B_hat) M (text after Eq. 22); re-sync after a pull-back.
            self.M = np.linalg.inv(B_new) if pulled or boxed else self.M - dt * (self.M @ B_dot @ self.M)
        self.B_hat = B_new

    def lyapunov(self, y, A, B) -> float:
        """V of Eq. (19) for the true parameters ``A``, ``B``."""
        A_t = self.A_hat - A
        B_t = self.B_hat - B
        g = self.gains
        return float(y @ self.P @ y
                     + np.trace(A_t.T @ np.linalg.solve(g.Gamma1, A_t))
                     + np.trace(B_t.T @ np.linalg.solve(g.Gamma2, B_t)))

    def min_singular_value_B_hat(self) -> float:
        """Smallest singular value of the current B_hat."""
        if self.B_hat.shape == (3, 3):
            return _sigma_min3(self.B_hat)
        return float(np.linalg.svd(self.B_hat, compute_uv=False)[-1])
