"""The class's own law and plant, for a plug-in's ``build``: SMRAC on any structured model with its input
limits (:class:`ClassController`) and RK4 of the class's equations with the truth's parameters
(:class:`ClassPlant`)."""

from __future__ import annotations

from typing import Optional

import numpy as np

from smrac_ros.core import SmracController, SmracGains, StructuredModel
from smrac_ros.core.law import SmracLaw
from smrac_ros.core.model import stack_models


class ClassController:
    """SMRAC on any structured model: the core law with the input limits, for a plug-in's ``build``. The shipped
    systems' SMRAC laws subclass it on their own models.

    Parameters
    ----------
    model : StructuredModel
    gains : SmracGains
    A_0, B_0 : ndarray
        The known model (the estimates' start).
    u_min, u_max : array_like, optional
        Input limits.
    sample_time : float
    **options
        ``SmracController``'s structure and boxes (``A_mask``, ``B_mask``, ``A_box_halfwidth``, ``B_box_halfwidth``).
    """

    def __init__(self, model: StructuredModel, gains: SmracGains, A_0, B_0, u_min=None, u_max=None,
                 sample_time: Optional[float] = None, **options) -> None:
        self.smrac = SmracController(model, gains, A_0, B_0, u_min=u_min, u_max=u_max, sample_time=sample_time,
                                     **options)
        self.A_0, self.B_0 = np.array(A_0, dtype=float), np.array(B_0, dtype=float)
        self.n = len(B_0)

    @property
    def estimates(self) -> SmracController:
        """What the records, the node and /diagnostics read of the law's model: A_hat, B_hat, flags."""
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

    @staticmethod
    def stack_rows(controllers) -> "SmracRows":
        """The members' laws as one, for the batch engine (``smrac_ros.systems.batch``)."""
        return SmracRows([c.smrac for c in controllers])


class SmracRows:
    """N members' SMRAC laws as the batch engine steps them (``smrac_ros.systems.batch``): the core's
    :class:`~smrac_ros.core.law.SmracLaw` of their laws, fed from the states and reference vectors of
    every member (each (N, ...)).

    Parameters
    ----------
    smracs : sequence of SmracController
        Each member's law (joined as they are: ``SmracLaw.stack``).
    sigma_rows : callable, optional
        ``sigma_rows(sigma, sigma_r) -> sigma`` the law takes of the measured sigma of every member
        (a system whose attitude set must be chosen nearest the reference); default the measured one.
    saturation_freeze : array of bool, optional
        Members whose estimates hold over a period whose command the limits clipped (where a system asks for it).
    reference_rows : callable, optional
        ``reference_rows(x, eta, ref, t) -> (omega_r, omega_r_dot)``: the rates every member tracks, when the
        system modifies the reference's by the measured state; default the reference's own.
    first_input_commanded : bool
        The actuators start on the first command, so the first step's positions are taken as it (a
        system's trimmed start).
    """

    def __init__(self, smracs, sigma_rows=None, saturation_freeze=None, reference_rows=None,
                 first_input_commanded: bool = False) -> None:
        self.law = SmracLaw.stack([c.law for c in smracs])
        self.n = self.law.B_0.shape[1]
        self._sigma_rows = sigma_rows
        self._reference_rows = reference_rows
        self._first_commanded = first_input_commanded
        self._started = False
        self._freeze = None if saturation_freeze is None or not np.any(saturation_freeze) else np.asarray(saturation_freeze)

    @property
    def A_hat(self) -> np.ndarray:
        return self.law.A_hat

    @property
    def B_hat(self) -> np.ndarray:
        return self.law.B_hat

    def command_rows(self, x, eta, ref, t: float = 0.0) -> np.ndarray:
        """u (N, n) for the measured states ``x`` (N, 2n), ``eta`` (N, m) and reference vectors ``ref`` (N, >= 3n)
        at ``t``."""
        n = self.n
        sigma_r = ref[:, 0:n]
        sigma = x[:, 0:n] if self._sigma_rows is None else self._sigma_rows(x[:, 0:n], sigma_r)
        omega_r, omega_r_dot = ((ref[:, n:2 * n], ref[:, 2 * n:3 * n]) if self._reference_rows is None
                                else self._reference_rows(x, eta, ref, t))
        return self.law.command(sigma, x[:, n:2 * n], eta, sigma_r, omega_r, omega_r_dot)

    def step_rows(self, dt: float, u, applied) -> None:
        """One step of every member's estimates (Eqs. 21-25, 32), the frozen ones held."""
        if self._first_commanded and not self._started:
            applied, self._started = u, True
        hold = None if self._freeze is None else self._freeze & self.law.saturated.any(axis=1)
        self.law.step_estimates(dt, u, applied, hold=hold)

    def reset_rows(self, rows) -> None:
        """Members ``rows`` back at their initial estimates (a departed member's frozen rows)."""
        L = self.law
        L.restart(rows, L.A_0[rows], L.B_0[rows])

    def keep_rows(self, rows) -> None:
        """Keep members ``rows`` only (a batch dropping its departed members)."""
        self.law.keep(rows)
        for part in (self._reference_rows, self._sigma_rows):
            if hasattr(part, "keep_rows"):
                part.keep_rows(rows)
        if self._freeze is not None:
            self._freeze = self._freeze[rows]

    def diagnostic_rows(self) -> np.ndarray:
        """:func:`law_diagnostics` of every member (N, 3n + 4)."""
        L = self.law
        y = L.last[1]
        V = np.einsum("ni,nij,nj->n", y, L.P, y)
        return np.concatenate([y, V[:, None], L.dead_zone_active[:, None].astype(float),
                               L.projection_active[:, None].astype(float), L.saturated.astype(float),
                               L.sigma_min_B_hat()[:, None]], 1)


def law_diagnostics(smrac: SmracController) -> np.ndarray:
    """[y (n), y^T P y, dead-zone flag, projection flag, saturation flags (n), sigma_min(B_hat)] of the last
    step of ``smrac`` (labels: ``System.diagnostic_labels``)."""
    y = smrac.last.y
    # assembled as a list: np.concatenate of five pieces cost as much as the SVD
    return np.array(y.tolist() + [float(y.dot(smrac.P).dot(y)), float(smrac.dead_zone_active),
                                  float(smrac.projection_active)]
                    + [float(s) for s in smrac.saturated.tolist()] + [smrac.min_singular_value_B_hat()])


def rk4(f, x, u, h: float, substeps: int):
    """``substeps`` classical RK4 steps of length ``h`` of x' = f(x, u), u held (one member's x, or N members' rows)."""
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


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
        self.x = rk4(self._f, self.x, u, dt / self.substeps, self.substeps)
        return self.x.copy()




class ClassPlants:
    """N :class:`ClassPlant` stepped together (the batch engine's plant for a plug-in that flies the class's
    own): RK4 of every member over the members' batched model (``core.model.stack_models``), row for row
    the arithmetic of :meth:`ClassPlant.step`."""

    def __init__(self, plants) -> None:
        self.plants = list(plants)
        self.model = stack_models([p.model for p in self.plants])
        self.A = np.stack([p.A for p in self.plants])
        self.B = np.stack([p.B for p in self.plants])
        self.d = np.stack([p.d for p in self.plants])
        self.x = np.stack([p.x for p in self.plants])
        self._x0 = self.x.copy()
        self.n, self.substeps = self.plants[0].n, self.plants[0].substeps
        n = self.n
        self.u_min = np.stack([np.full(n, -np.inf) if p.u_min is None else np.asarray(p.u_min, float) for p in self.plants])
        self.u_max = np.stack([np.full(n, np.inf) if p.u_max is None else np.asarray(p.u_max, float) for p in self.plants])
        self._limited = any(p.u_min is not None for p in self.plants)
        self.eta = np.zeros((len(self.plants), 0))
        self.applied = np.zeros((len(self.plants), n))

    @classmethod
    def of(cls, plants):
        """The plants as one, or None unless every one is a :class:`ClassPlant` with the same substeps."""
        plants = list(plants)
        if not all(type(p) is ClassPlant for p in plants) or len({p.substeps for p in plants}) > 1:
            return None
        return cls(plants)

    def reset_rows(self, rows) -> None:
        """Members ``rows`` back at their start (a departed member's frozen rows)."""
        self.x[rows] = self._x0[rows]

    def damage_rows(self, rows, delta_A, delta_B) -> None:
        """Members ``rows``' truth moves by ``delta_A``, ``delta_B`` (``ClassPlant.damage``, one each)."""
        for r, dA, dB in zip(rows, delta_A, delta_B):
            self.A[r], self.B[r] = self.A[r] + dA, self.B[r] + dB

    def _f(self, x, u):
        n = self.n
        sigma, omega = x[:, :n], x[:, n:]
        J, g, H = self.model.dynamics(sigma, omega, self.eta)
        mv = lambda M, v: np.einsum("nij,nj->ni", M, v)       # noqa: E731
        return np.concatenate([mv(J, omega), mv(self.A, g) + mv(self.B, u) + H + self.d], 1)

    def step(self, u, dt: float) -> np.ndarray:
        """One control period of every member with its command held (``ClassPlant.step``)."""
        if self._limited:
            u = np.minimum(np.maximum(u, self.u_min), self.u_max)
        self.applied = u
        self.x = rk4(self._f, self.x, u, dt / self.substeps, self.substeps)
        return self.x.copy()
