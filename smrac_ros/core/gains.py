"""Design gains of the SMRAC law and their validation."""

from __future__ import annotations

from typing import Optional

import numpy as np
import scipy.linalg


def _as_matrix(name: str, value, n: Optional[int] = None) -> np.ndarray:
    """A finite float matrix; a scalar ``c`` becomes ``c * I`` when ``n`` is known."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        if n is None:
            raise ValueError(f"{name}: a scalar needs the dimension n to be known; pass a matrix")
        arr = float(arr) * np.eye(n)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name}: expected a square matrix, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: expected shape ({n}, {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains non-finite values: {arr.tolist()}")
    return arr


def require_spd(name: str, M: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``M`` is symmetric positive definite."""
    if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
        raise ValueError(f"{name}: must be symmetric, got {M.tolist()}")
    eig = np.linalg.eigvalsh(M)
    if eig.min() <= 0:
        raise ValueError(f"{name}: must be positive definite, smallest eigenvalue is {eig.min():.6g}")


class SmracGains:
    """Gains of the SMRAC law, validated on construction.

    Parameters
    ----------
    Am : array_like, (n, n)
        Hurwitz matrix of the error dynamics y' = A_m y (Eqs. 10, 13).
    lam : float
        lambda > 0 of the modified error y = s' + lambda s (text after Eq. 11).
    R : array_like, (n, n) or float
        R = R^T > 0 of the Lyapunov equation P A_m + A_m^T P = -R (after Eq. 22).
    Gamma1, Gamma2 : array_like, (n, n) or float
        Adaptation gains of Eqs. (21) and (22), symmetric positive definite. They multiply
        J^T P y from the left, so they are n x n (Eq. 19: Tr(A~^T Gamma1^-1 A~)).
    nu : float, default 0
        Fixed-nu leakage of Eqs. (24)-(25); 0 gives the ideal laws (21)-(22).
    dead_zone : float or array_like (n,), default 0
        Half-width y_dz^0 of the continuous dead zone of Eq. (32), per component of y; 0 is off.
    adapt : bool, default True
        False freezes the estimates (the paper's dynamic-inversion baseline, Figs. 8-10).
    b_floor : float, optional
        Floor epsilon of the B_hat projection (see ``SmracController``); None is off.
    propagate_inverse : bool, default False
        Propagate M = B_hat^-1 by dM/dt = -M (dB_hat/dt) M (text after Eq. 22) instead of
        solving with B_hat at every step.

    Beyond the paper: options against unmodelled actuator dynamics and delay (all off by default;
    ``SmracController`` documents each law)

    hedge : bool, default False
        Pseudo-control hedging in the error space: the adaptive law sees the error the actuator
        shortfall did not cause, and regresses on the applied actuator positions.
    e_mod : float, default 0
        e-modification: leakage ``-e_mod |y| (Theta_hat - Theta_0)`` towards the initial estimates.
    normalize : float, default 0
        kappa of the normalised law: the rates are divided by ``1 + kappa (|g|^2 + |u|^2)``.
    box_fraction : float, optional
        Projection bounds: every adapted entry stays within ``Theta_0 +- box_fraction |Theta_0|``.
    filter_bandwidth : float, default 0
        Low-pass filter [rad/s] on the adaptive part of the command (the L1 idea); 0 is off.
    """

    def __init__(
        self,
        Am,
        lam,
        R,
        Gamma1,
        Gamma2,
        nu: float = 0.0,
        dead_zone=0.0,
        adapt: bool = True,
        b_floor: Optional[float] = None,
        propagate_inverse: bool = False,
        hedge: bool = False,
        e_mod: float = 0.0,
        normalize: float = 0.0,
        box_fraction: Optional[float] = None,
        filter_bandwidth: float = 0.0,
    ) -> None:
        self.Am = _as_matrix("Am", Am)
        n = self.Am.shape[0]
        eig = np.linalg.eigvals(self.Am)
        if eig.real.max() >= 0:
            raise ValueError(
                f"Am: must be Hurwitz (all eigenvalues in the open left half-plane), "
                f"largest real part is {eig.real.max():.6g}"
            )
        lam_f = _finite_scalar("lam", lam)
        if lam_f <= 0:
            raise ValueError(f"lam: must be > 0, got {lam_f}")
        self.lam = lam_f
        self.R = _as_matrix("R", R, n)
        require_spd("R", self.R)
        self.Gamma1 = _as_matrix("Gamma1", Gamma1, n)
        require_spd("Gamma1", self.Gamma1)
        self.Gamma2 = _as_matrix("Gamma2", Gamma2, n)
        require_spd("Gamma2", self.Gamma2)
        self.nu = _finite_scalar("nu", nu)
        if self.nu < 0:
            raise ValueError(f"nu: must be >= 0, got {self.nu}")
        dz = np.asarray(dead_zone, dtype=float)
        if dz.ndim == 0:
            dz = np.full(n, float(dz))
        if dz.shape != (n,):
            raise ValueError(f"dead_zone: expected a scalar or shape ({n},), got shape {dz.shape}")
        if not np.all(np.isfinite(dz)) or np.any(dz < 0):
            raise ValueError(f"dead_zone: must be finite and >= 0, got {dz.tolist()}")
        self.dead_zone = dz
        self.adapt = bool(adapt)
        if b_floor is not None:
            b_floor = _finite_scalar("b_floor", b_floor)
            if not 0 < b_floor < 1:
                raise ValueError(f"b_floor: must lie in (0, 1) or be None, got {b_floor}")
        self.b_floor = b_floor
        self.propagate_inverse = bool(propagate_inverse)
        self.hedge = bool(hedge)
        self.e_mod = _non_negative("e_mod", e_mod)
        self.normalize = _non_negative("normalize", normalize)
        self.filter_bandwidth = _non_negative("filter_bandwidth", filter_bandwidth)
        if box_fraction is not None:
            box_fraction = _finite_scalar("box_fraction", box_fraction)
            if box_fraction <= 0:
                raise ValueError(f"box_fraction: must be > 0 or None, got {box_fraction}")
        self.box_fraction = box_fraction
        # P A_m + A_m^T P = -R  (after Eq. 22); scipy solves a X + X a^T = q with a = A_m^T.
        self.P = scipy.linalg.solve_continuous_lyapunov(self.Am.T, -self.R)
        self.P = 0.5 * (self.P + self.P.T)

    def replaced(self, **changes) -> "SmracGains":
        """A copy with some gains changed, validated as at construction."""
        kw = dict(Am=self.Am, lam=self.lam, R=self.R, Gamma1=self.Gamma1, Gamma2=self.Gamma2, nu=self.nu,
                  dead_zone=self.dead_zone, adapt=self.adapt, b_floor=self.b_floor,
                  propagate_inverse=self.propagate_inverse, hedge=self.hedge, e_mod=self.e_mod,
                  normalize=self.normalize, box_fraction=self.box_fraction, filter_bandwidth=self.filter_bandwidth)
        kw.update(changes)
        return SmracGains(**kw)

    @property
    def n(self) -> int:
        """Number of position (and velocity) coordinates."""
        return self.Am.shape[0]


def _finite_scalar(name: str, value) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(out):
        raise ValueError(f"{name}: must be finite, got {out}")
    return out


def _non_negative(name: str, value) -> float:
    out = _finite_scalar(name, value)
    if out < 0:
        raise ValueError(f"{name}: must be >= 0, got {out}")
    return out
