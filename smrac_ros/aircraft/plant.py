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
        self._rk4 = ac._float_rk4(params)
        self._limits = [list(map(float, v)) for v in (params.surface_rate, params.surface_min, params.surface_max)]
        self._first = True

    def actuate(self, command, dt: float) -> np.ndarray:
        """Surface positions held over the next period: rate-limited, then position-limited.

        The first command is taken as the initial actuator position (trimmed start).
        """
        # per axis in floats (np.clip costs more than the whole limit logic on 3 values)
        rate, lo, hi = self._limits
        cmd = [float(c) for c in command]
        if self._first:
            target = cmd
            self._first = False
        else:
            target = [s + min(max(c - s, -rt * dt), rt * dt) for c, s, rt in zip(cmd, self.surfaces.tolist(), rate)]
        self.surfaces = np.array([min(max(t, a), b) for t, a, b in zip(target, lo, hi)])
        return self.surfaces

    def step(self, command, dt: float) -> np.ndarray:
        """Apply ``command`` [rad] for ``dt`` seconds; returns the new state."""
        return self.integrate(self.actuate(command, dt), dt)

    def integrate(self, u, dt: float) -> np.ndarray:
        """Integrate the state over ``dt`` with surface positions ``u`` held (RK4 substeps)."""
        self.x = np.array(self._rk4(self.x.tolist(), list(map(float, u)), self.d.tolist(), dt, self.substeps))
        return self.x
