"""The simulated airplane: perturbed 8-state model, actuator limits, constant disturbance."""

from __future__ import annotations

import numpy as np

from smrac_ros.aircraft import model as ac


class AircraftPlant:
    """The true airplane, stepped with a zero-order-hold surface command.

    Parameters
    ----------
    params : AircraftParams
        True (perturbed) derivatives and the actuator limits (rad, rad/s; inf = none).
    x0 : ndarray (8,)
        Initial state [phi, theta, psi, p, q, r, alpha, beta].
    d : ndarray (3,)
        Constant disturbance on p', q', r' [rad/s^2].
    substeps : int
        RK4 substeps per control period.
    """

    def __init__(self, params: ac.AircraftParams, x0, d, substeps: int = 4) -> None:
        self.params = params
        self.x = np.array(x0, dtype=float)
        self.d = np.array(d, dtype=float)
        self.substeps = int(substeps)
        self.surfaces = np.zeros(3)          # actuator positions [rad]
        self._rhs = ac._float_rhs(params)
        self._first = True

    def actuate(self, command, dt: float) -> np.ndarray:
        """Surface positions held over the next period: rate-limited, then position-limited.

        The first command is taken as the initial actuator position (trimmed start).
        """
        P = self.params
        cmd = np.asarray(command, dtype=float)
        if self._first:
            target = cmd
            self._first = False
        else:
            step = np.clip(cmd - self.surfaces, -P.surface_rate * dt, P.surface_rate * dt)
            target = self.surfaces + step
        self.surfaces = np.clip(target, P.surface_min, P.surface_max)
        return self.surfaces

    def step(self, command, dt: float) -> np.ndarray:
        """Apply ``command`` [rad] for ``dt`` seconds; returns the new state."""
        return self.integrate(self.actuate(command, dt), dt)

    def integrate(self, u, dt: float) -> np.ndarray:
        """Integrate the state over ``dt`` with surface positions ``u`` held (RK4 substeps)."""
        self.x = ac.rk4_hold(self._rhs, self.x, u, self.d, dt, self.substeps)
        return self.x
