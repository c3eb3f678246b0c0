"""Error signals and the SMRAC control and adaptive laws (Eqs. 5-25, 32)."""

from __future__ import annotations

from typing import Optional

import math

import numpy as np

from smrac_ros.core.adaptive import BHatProjection
from smrac_ros.core.gains import SmracGains
from smrac_ros.core import law_kernels
from smrac_ros.core.model import StructuredModel, stack_models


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
        box = None
        if gains.box_fraction is not None:
            f = gains.box_fraction
            half = [f * np.abs(A_hat), f * np.abs(B_hat)]
            for j, (name, floor) in enumerate((("A_box_halfwidth", A_box_halfwidth), ("B_box_halfwidth", B_box_halfwidth))):
                if floor is None:
                    continue
                floor = np.array(floor, dtype=float)
                shape = (A_hat, B_hat)[j].shape
                if floor.shape != shape or not np.all(floor >= 0):
                    raise ValueError(f"{name}: expected {shape} non-negative numbers, got {floor.tolist()}")
                half[j] = np.maximum(half[j], floor)
            box = [(M - h, M + h) for M, h in zip((A_hat, B_hat), half)]
        filter_gain = 0.0
        if gains.filter_bandwidth > 0:
            if sample_time is None or not float(sample_time) > 0:
                raise ValueError(f"sample_time: the low-pass filter (filter_bandwidth {gains.filter_bandwidth}) "
                                 f"needs the control period > 0, got {sample_time!r}")
            filter_gain = 1.0 - math.exp(-gains.filter_bandwidth * float(sample_time))
        lo = self.u_min if self.u_min is not None else np.full(n, -np.inf)
        hi = self.u_max if self.u_max is not None else np.full(n, np.inf)
        self.law = SmracLaw.of_member(model, gains, A_hat, B_hat, self.A_mask, self.B_mask, lo, hi, box, filter_gain)
        self._shapes_checked = False

    # -- the member's state: row 0 of its batch of one -------------------------------------
    @property
    def gains(self) -> SmracGains:
        return self.law.gains[0]

    @property
    def A_hat(self) -> np.ndarray:
        return self.law.A_hat[0]

    @A_hat.setter
    def A_hat(self, value) -> None:
        self.law.A_hat[0] = value

    @property
    def B_hat(self) -> np.ndarray:
        return self.law.B_hat[0]

    @B_hat.setter
    def B_hat(self, value) -> None:
        self.law.B_hat[0] = value
        if self.law.use_M[0]:
            self.law.M[0] = np.linalg.inv(self.law.B_hat[0])

    @property
    def A_0(self) -> np.ndarray:
        return self.law.A_0[0]

    @property
    def B_0(self) -> np.ndarray:
        return self.law.B_0[0]

    @property
    def M(self) -> Optional[np.ndarray]:
        """B_hat^-1 as propagated (``gains.propagate_inverse``), else None."""
        return self.law.M[0] if self.law.use_M[0] else None

    @property
    def e_h(self) -> np.ndarray:
        return self.law.e_h[0]

    @property
    def P(self) -> np.ndarray:
        return self.law.P[0]

    @property
    def projection(self):
        return self.law.projections[0]

    @property
    def saturated(self) -> np.ndarray:
        return self.law.saturated[0]

    @property
    def projection_active(self) -> bool:
        return bool(self.law.projection_active[0])

    @property
    def dead_zone_active(self) -> bool:
        return bool(self.law.dead_zone_active[0])

    @property
    def last(self) -> Optional[_LawSignals]:
        """J(sigma), y and g of the last :meth:`command`."""
        last = self.law.last
        return None if last is None else _LawSignals(last[0].J[0], last[1][0], last[0].g[0])

    @property
    def input_limits(self):
        """(lo, hi) of the command (-inf / inf where unlimited)."""
        return self.law.lo[0], self.law.hi[0]

    @property
    def box(self):
        """((A_lo, A_hi), (B_lo, B_hi)) of ``gains.box_fraction``, or None."""
        L = self.law
        return ((L.A_lo[0], L.A_hi[0]), (L.B_lo[0], L.B_hi[0])) if L.has_box[0] else None

    @property
    def filter_gain(self) -> float:
        """1 - e^(-w T) of ``gains.filter_bandwidth`` (0: no filter)."""
        return float(self.law.filter_gain[0])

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
        self.law.set_gains(0, new)

    def limit_inputs(self, u_min, u_max) -> None:
        """Narrow the input limits to ``u_min``, ``u_max`` (n each, inf = none) where they are tighter
        (the scenario's actuators, which the law is told of)."""
        L = self.law
        n = L.lo.shape[1]
        lo = np.maximum(L.lo[0], np.asarray(u_min, dtype=float).reshape(n))
        hi = np.minimum(L.hi[0], np.asarray(u_max, dtype=float).reshape(n))
        if np.any(lo >= hi):
            raise ValueError(f"u_min/u_max: need u_min < u_max, got {lo.tolist()} / {hi.tolist()}")
        L.lo[0], L.hi[0] = lo, hi
        self.u_min, self.u_max = lo.copy(), hi.copy()

    def reset_estimates(self, A_hat, B_hat) -> None:
        """Restart the adaptation from ``A_hat``, ``B_hat`` (hedge and filter states cleared)."""
        A_hat, B_hat = np.array(A_hat, dtype=float), np.array(B_hat, dtype=float)
        if A_hat.shape != self.A_hat.shape or B_hat.shape != self.B_hat.shape:
            raise ValueError(f"A_hat, B_hat: expected shapes {self.A_hat.shape}, {self.B_hat.shape}, "
                             f"got {A_hat.shape}, {B_hat.shape}")
        if not (np.all(np.isfinite(A_hat)) and np.all(np.isfinite(B_hat))) or np.linalg.matrix_rank(B_hat) < B_hat.shape[0]:
            raise ValueError("A_hat, B_hat: must be finite, and B_hat invertible")
        self.law.restart(np.array([0]), A_hat[None], B_hat[None])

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
        the tests hold the two to 1e-10. This member is the batch of one of :class:`SmracLaw`.
        """
        if not self._shapes_checked:
            self._check_shapes(self.signals(sigma, omega, eta, sigma_r, omega_r, omega_r_dot))
        u = self.law.command(sigma[None], omega[None], None if eta is None else eta[None], sigma_r[None],
                             omega_r[None], omega_r_dot[None])[0]
        if not np.isfinite(u.sum()):
            self._diagnose(sigma=sigma, omega=omega, eta=eta, sigma_r=sigma_r, omega_r=omega_r,
                           omega_r_dot=omega_r_dot)
        return u

    def estimate_rates(self, sigma, omega, eta, sigma_r, omega_r, u):
        """Time derivatives of A_hat and B_hat (Eqs. 21-22, 24-25, 32, projection) at the last
        :meth:`command`'s signals (the arguments name the instant; they are those of that call).

        Parameters
        ----------
        sigma, omega, eta, sigma_r, omega_r : as in :meth:`command`
        u : ndarray (n,)
            The control that is applied.

        Returns
        -------
        (A_hat_dot, B_hat_dot) : ndarray (n, p), ndarray (n, n)
        """
        return self.adaptation_rates(u)

    def adaptation_rates(self, u, applied=None, e_h=None):
        """(A_dot, B_dot) at the last :meth:`command`'s signals for the command ``u``; with ``gains.hedge``
        on the hedge state ``e_h`` (default: the law's own) and the regressor ``applied`` (a
        continuous-time integration carries its own e_h)."""
        if self.law.last is None:
            raise RuntimeError("estimate_rates: call command() first")
        u = np.asarray(u, dtype=float)[None]
        applied = u if applied is None else np.asarray(applied, dtype=float)[None]
        if e_h is not None:
            self.law.e_h[0] = e_h
        A_dot, B_dot, _ = self.law.rates(u, applied)
        return A_dot[0], B_dot[0]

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
        if self.law.last is None:
            raise RuntimeError("step_estimates: call command() first")
        if self.law.hedge[0] and applied is None:
            raise ValueError("applied: the hedged law (gains.hedge) needs the actuator positions")
        u = np.asarray(u, dtype=float)[None]
        self.law.step_estimates(dt, u, None if applied is None else np.asarray(applied, dtype=float)[None])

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
        return sigma_min(self.B_hat)


def sigma_min(B: np.ndarray) -> float:
    """Smallest singular value of ``B`` (the closed form for 3 x 3)."""
    if B.shape == (3, 3):
        return _sigma_min3(B)
    return float(np.linalg.svd(B, compute_uv=False)[-1])


def sigma_min_rows(B: np.ndarray) -> np.ndarray:
    """:func:`sigma_min` of every member's (N, n, n) matrix (compiled for 3 x 3)."""
    if B.shape[1:] == (3, 3):
        return law_kernels.sigma_min3_rows(B)
    return np.linalg.svd(B, compute_uv=False)[:, -1]


class SmracLaw:
    """The SMRAC law of N members at once, over a leading member axis (Eqs. 5-25, 32 and the options of
    :class:`SmracController`).

    Every state and gain is an array whose first axis is the member: A_hat (N, n, p), B_hat (N, n, n), the
    hedge state e_h and the filter state (N, n), A_m, P and the Gammas (N, n, n), and so on; a member
    without an option carries its neutral value (no box: +-inf; no mask: ones). The arithmetic is the
    compiled :mod:`smrac_ros.core.law_kernels`; the user's callables come in through the batched model
    (``smrac_ros.core.model.stack_models``). :class:`SmracController` is one member, the batch of one;
    :meth:`stack` joins members into one batch (a campaign's).
    """

    # the member-axis arrays (stack and keep go through these)
    ROWS = ("A_hat", "B_hat", "A_0", "B_0", "A_mask", "B_mask", "e_h", "u_ad", "u_ad_next", "M", "use_M",
            "Am", "lam", "P", "Gamma1", "Gamma2", "half_nu", "dead_zone", "use_dead_zone", "adapt", "hedge", "e_mod",
            "kappa", "filter_gain", "has_box", "A_lo", "A_hi", "B_lo", "B_hi", "lo", "hi", "saturated",
            "projection_active", "dead_zone_active")

    def __init__(self, members, gains, projections, arrays) -> None:
        self.members = list(members)              # each member's StructuredModel
        self.model = stack_models(self.members)
        self.gains = list(gains)
        self.projections = list(projections)
        self.any_projection = any(p is not None for p in self.projections)
        for k in self.ROWS:
            setattr(self, k, arrays[k])
        self.last = None                           # (LawTerms, y) of the last command

    @property
    def n_members(self) -> int:
        return self.A_hat.shape[0]

    @classmethod
    def of_member(cls, model, gains: SmracGains, A_hat, B_hat, A_mask, B_mask, lo, hi, box, filter_gain) -> "SmracLaw":
        """The batch of one member (validated by :class:`SmracController`)."""
        n, p = A_hat.shape
        inf = ((np.full((n, p), -np.inf), np.full((n, p), np.inf)), (np.full((n, n), -np.inf), np.full((n, n), np.inf)))
        (A_lo, A_hi), (B_lo, B_hi) = box if box is not None else inf
        arrays = dict(A_hat=A_hat, B_hat=B_hat, A_0=A_hat.copy(), B_0=B_hat.copy(),
                      A_mask=np.ones((n, p)) if A_mask is None else A_mask,
                      B_mask=np.ones((n, n)) if B_mask is None else B_mask,
                      e_h=np.zeros(n), u_ad=np.zeros(n), u_ad_next=np.zeros(n),
                      M=np.linalg.inv(B_hat) if gains.propagate_inverse else np.zeros((n, n)),
                      use_M=np.array(gains.propagate_inverse), filter_gain=np.array(float(filter_gain)),
                      has_box=np.array(box is not None), A_lo=A_lo, A_hi=A_hi, B_lo=B_lo, B_hi=B_hi,
                      lo=np.array(lo, dtype=float), hi=np.array(hi, dtype=float), saturated=np.zeros(n, dtype=bool),
                      projection_active=np.array(False), dead_zone_active=np.array(False), **_gain_rows(gains))
        projection = (BHatProjection(B_hat.copy(), gains.b_floor, gains.Gamma2, B_mask)
                      if gains.b_floor is not None else None)
        return cls([model], [gains], [projection], {k: np.asarray(v)[None].copy() for k, v in arrays.items()})

    @classmethod
    def stack(cls, laws) -> "SmracLaw":
        """One batch of the members of ``laws`` (each a batch, usually of one), in order: their state as it is."""
        laws = list(laws)
        return cls([m for L in laws for m in L.members], [g for L in laws for g in L.gains],
                   [p for L in laws for p in L.projections],
                   {k: np.concatenate([getattr(L, k) for L in laws]) for k in cls.ROWS})

    def keep(self, rows) -> None:
        """Keep members ``rows`` only (a campaign's batch drops its departed members)."""
        rows = np.asarray(rows)
        for k in self.ROWS:
            setattr(self, k, getattr(self, k)[rows])
        self.members = [self.members[i] for i in rows]
        self.model = self.model.keep(rows)
        self.gains = [self.gains[i] for i in rows]
        self.projections = [self.projections[i] for i in rows]
        self.last = None

    def set_gains(self, row: int, gains: SmracGains) -> None:
        """Member ``row`` flies ``gains`` from now on (its estimates and states kept; ``SmracController.retune``)."""
        for k, v in _gain_rows(gains).items():
            getattr(self, k)[row] = v
        self.gains[row] = gains
        if self.projections[row] is not None:
            self.projections[row].Gamma2 = gains.Gamma2

    def restart(self, rows, A_hat, B_hat) -> None:
        """Members ``rows`` start again from ``A_hat``, ``B_hat`` (N_rows, ...): hedge and filter states cleared."""
        self.A_hat[rows], self.B_hat[rows] = A_hat, B_hat
        for r in np.atleast_1d(rows):
            if self.use_M[r]:
                self.M[r] = np.linalg.inv(self.B_hat[r])
        self.e_h[rows] = 0.0
        self.u_ad[rows] = self.u_ad_next[rows] = 0.0

    def command(self, sigma, omega, eta, sigma_r, omega_r, omega_r_dot) -> np.ndarray:
        """u (N, n) of Eq. (17) for every member (each argument (N, ...); ``eta`` may be None)."""
        T = self.model.law_terms(sigma, omega, eta, sigma_r, omega_r)
        u, y, self.u_ad_next, self.saturated = law_kernels.command(
            T.J_inv, T.J_r, T.J_dot, T.J_r_dot, T.sigma_dot, T.sigma_r_dot, sigma - sigma_r, omega, omega_r,
            omega_r_dot, T.H, T.g, self.Am, self.lam, self.A_hat, self.B_hat, self.A_0, self.B_0, self.M, self.use_M,
            self.filter_gain, self.u_ad, self.lo, self.hi)
        self.last = (T, y)
        return u

    def rates(self, u, applied):
        """(A_dot, B_dot, dead_zone_active) of Eqs. (21)-(25), (32) at the last command's signals (no projection)."""
        T, y = self.last
        return law_kernels.rates(T.J, y, self.e_h, T.g, u, applied, self.A_hat, self.B_hat, self.A_0, self.B_0,
                                 self.P, self.Gamma1, self.Gamma2, self.half_nu, self.dead_zone, self.use_dead_zone,
                                 self.adapt, self.e_mod, self.kappa, self.A_mask, self.B_mask, self.hedge)

    HELD = ("A_hat", "B_hat", "M", "e_h", "u_ad", "projection_active", "dead_zone_active")

    def step_estimates(self, dt: float, u, applied=None, hold=None) -> None:
        """One forward-Euler step of every member's estimates, hedge and filter states (``SmracController``);
        the members in ``hold`` (N bools) keep every one of them as it is (a saturation freeze)."""
        if hold is not None and hold.any():
            kept = {k: getattr(self, k)[hold].copy() for k in self.HELD}
            self.step_estimates(dt, u, applied)
            for k, v in kept.items():
                getattr(self, k)[hold] = v
            return
        T = self.last[0]
        applied = u if applied is None else applied
        self.u_ad = self.u_ad_next
        A_dot, B_dot, self.dead_zone_active = self.rates(u, applied)
        projected = np.zeros(self.n_members, dtype=bool)
        if self.any_projection:
            for r, proj in enumerate(self.projections):
                if proj is not None and self.adapt[r]:
                    B_dot[r], projected[r] = proj.project_rate(self.B_hat[r], B_dot[r])
        if self.hedge.any():
            self.e_h = law_kernels.hedge_step(self.e_h, self.Am, T.J, self.B_hat, u, applied, self.hedge, dt)
        A_new, B_new, boxed = law_kernels.euler_box(self.A_hat, self.B_hat, A_dot, B_dot, dt, self.has_box,
                                                    self.A_lo, self.A_hi, self.B_lo, self.B_hi)
        pulled = np.zeros_like(projected)
        if self.any_projection:
            for r, proj in enumerate(self.projections):
                if proj is not None:
                    B_new[r], pulled[r] = proj.pull_back(B_new[r])
        if self.use_M.any():
            # (d/dt) B_hat^-1 = -M (d/dt B_hat) M (text after Eq. 22); re-sync after a pull-back or the box.
            for r in np.flatnonzero(self.use_M):
                self.M[r] = (np.linalg.inv(B_new[r]) if pulled[r] or boxed[r]
                             else self.M[r] - dt * (self.M[r] @ B_dot[r] @ self.M[r]))
        self.projection_active = projected | boxed | pulled
        self.A_hat, self.B_hat = A_new, B_new

    def sigma_min_B_hat(self) -> np.ndarray:
        """sigma_min(B_hat) of every member (N,)."""
        return sigma_min_rows(self.B_hat)


def _gain_rows(gains: SmracGains) -> dict:
    """One member's gains as the law's per-member entries."""
    return dict(Am=gains.Am, lam=np.array(float(gains.lam)), P=gains.P, Gamma1=gains.Gamma1, Gamma2=gains.Gamma2,
                half_nu=np.array(0.5 * gains.nu), dead_zone=gains.dead_zone,
                use_dead_zone=np.array(bool(np.any(gains.dead_zone > 0))), adapt=np.array(gains.adapt),
                hedge=np.array(gains.hedge), e_mod=np.array(gains.e_mod), kappa=np.array(gains.normalize))
