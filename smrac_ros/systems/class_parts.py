"""The class's own law and plant, for a plug-in's ``build``: SMRAC on any structured model with its input
limits (:class:`ClassController`) and RK4 of the class's equations with the truth's parameters
(:class:`ClassPlant`)."""

from __future__ import annotations

from typing import Optional

import numpy as np

from smrac_ros.core import SmracController, SmracGains, StructuredModel


class ClassController:
    """SMRAC on any structured model: the core law with the input limits, for a plug-in's ``build``.

    Parameters
    ----------
    model : StructuredModel
    gains : SmracGains
    A_0, B_0 : ndarray
        The known model (the estimates' start).
    u_min, u_max : array_like, optional
        Input limits.
    sample_time : float
    """

    def __init__(self, model: StructuredModel, gains: SmracGains, A_0, B_0, u_min=None, u_max=None,
                 sample_time: Optional[float] = None) -> None:
        self.smrac = SmracController(model, gains, A_0, B_0, u_min=u_min, u_max=u_max, sample_time=sample_time)
        self.A_0, self.B_0 = np.array(A_0, dtype=float), np.array(B_0, dtype=float)
        self.n = len(B_0)

    @property
    def estimates(self) -> SmracController:
        return self.smrac

    def command(self, x, eta, ref) -> np.ndarray:
        n = self.n
        return self.smrac.command(x[0:n], x[n:2 * n], eta, ref.sigma_r, ref.omega_r, ref.omega_r_dot)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        self.smrac.step_estimates(dt, u, applied)

    def diagnostics(self) -> np.ndarray:
        """The law's own state of the last step (``law_diagnostics``)."""
        return law_diagnostics(self.smrac)

    def reset_estimates(self) -> None:
        """Back to the known model's A and B (the adaptation restarts from them)."""
        self.smrac.reset_estimates(self.A_0, self.B_0)


def law_diagnostics(smrac: SmracController) -> np.ndarray:
    """[y (n), y^T P y, dead-zone flag, projection flag, saturation flags (n), sigma_min(B_hat)] of the last
    step of ``smrac`` (labels: ``System.diagnostic_labels``)."""
    y = smrac.last.y
    # assembled as a list: np.concatenate of five pieces cost as much as the SVD
    return np.array(y.tolist() + [float(y.dot(smrac.P).dot(y)), float(smrac.dead_zone_active),
                                  float(smrac.projection_active)]
                    + [float(s) for s in smrac.saturated.tolist()] + [smrac.min_singular_value_B_hat()])


class ClassPlant:
    """A plant of the class itself: RK4 of sigma' = J(sigma) omega, omega' = A g + B u + H + d with the
    truth's A, B and d, ``substeps`` steps a period, the input clipped to its limits. A plug-in's
    plant when it has no other (eta: none).

    Parameters
    ----------
    model : StructuredModel
    A, B : ndarray
        The truth's parameters.
    x0 : array_like (2n,)
    d : array_like (n,), optional
    u_min, u_max : array_like (n,), optional
    substeps : int
    """

    def __init__(self, model: StructuredModel, A, B, x0, d=None, u_min=None, u_max=None, substeps: int = 4) -> None:
        self.model, self.A, self.B = model, np.asarray(A, float), np.asarray(B, float)
        self.n = self.B.shape[0]
        self.x = np.array(x0, dtype=float)
        self.d = np.zeros(self.n) if d is None else np.asarray(d, float)
        self.u_min, self.u_max = u_min, u_max
        self.substeps = int(substeps)
        self.eta = np.zeros(0)
        self.applied = np.zeros(self.n)

    def _f(self, x, u):
        n, m = self.n, self.model
        sigma, omega = x[:n], x[n:]
        return np.concatenate([m.J(sigma) @ omega, m.omega_dot(self.A, self.B, sigma, omega, self.eta, u, self.d)])

    def damage(self, delta_A, delta_B) -> None:
        """The truth's A and B move by ``delta_A``, ``delta_B`` (``faults.parameters_fraction``)."""
        self.A, self.B = self.A + delta_A, self.B + delta_B

    def step(self, u, dt: float) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if self.u_min is not None:
            u = np.clip(u, self.u_min, self.u_max)
        self.applied = u
        h = dt / self.substeps
        x = self.x
        for _ in range(self.substeps):
            k1 = self._f(x, u)
            k2 = self._f(x + 0.5 * h * k1, u)
            k3 = self._f(x + 0.5 * h * k2, u)
            k4 = self._f(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        return x.copy()


