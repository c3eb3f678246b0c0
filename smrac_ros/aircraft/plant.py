"""The simulated airplane: perturbed 8-state model, actuators, constant disturbance."""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.systems.actuators import ActuatedInput, InputFault
from smrac_ros.systems.system import PlantFailure  # noqa: F401  (what the airplane's plants raise)


class FaultSpec(InputFault):
    """What changes in flight, from the period that starts at step ``step`` on (``faults.*`` keys): the
    class's ``InputFault`` on the three surfaces, plus the damage as the airplane takes it.

    Parameters
    ----------
    step : int
        First control period with the fault (t_k >= ``faults.time_s``).
    effectiveness : tuple of 3 floats
        Fraction of each surface's effect left (aileron, rudder, elevator): the airframe sees
        ``effectiveness * delta`` while the surface sensors still read delta.
    stuck : int or None
        Index of a surface frozen at its position when the fault happens.
    damaged : AircraftParams or None
        The true airplane after the fault (a second draw of its derivatives). The structured plant
        flies it; JSBSim, whose aerodynamics are its tables, gets the difference as body moments:
        ``damage_accel(x, delta)`` = (A_damaged - A) g(x) + (B_damaged - B) delta, A and B the
        identified model's.
    delta_A, delta_B : ndarray or None
        A_damaged - A and B_damaged - B (``damage_accel``'s).
    regressor : callable or None
        g(sigma, omega, eta) of the model the damage is drawn on (for ``damage_accel``).
    """

    def __init__(self, step: int, effectiveness: Tuple[float, float, float] = (1.0, 1.0, 1.0),
                 stuck: Optional[int] = None, damaged: Optional[object] = None, delta_A: Optional[np.ndarray] = None,
                 delta_B: Optional[np.ndarray] = None, regressor: Optional[object] = None) -> None:
        super().__init__(step, effectiveness, stuck, delta_A, delta_B)
        self.damaged, self.regressor = damaged, regressor

    def damage_accel(self, x, delta) -> np.ndarray:
        """The angular acceleration the damage adds at state ``x`` (8,) and surfaces ``delta`` (3,) [rad/s^2]."""
        x = np.asarray(x, dtype=float)
        return self.delta_A.dot(self.regressor(x[0:3], x[3:6], x[6:8])) + self.delta_B.dot(np.asarray(delta, float))


class ActuatedPlant(ActuatedInput):
    """What every plant backend shares: the class's actuators (delay, lag, limits; ``smrac_ros.systems.
    actuators``) on the three surfaces, under the airplane's names.

    Parameters
    ----------
    surface_rate, surface_min, surface_max : array (3,)
        Actuator limits [rad/s, rad] (inf = none), passed in this order as ``ActuatedInput``'s
        ``rate``, ``lo`` and ``hi``.
    substeps, bandwidth, delay_steps : as ``AircraftPlant``.

    ``fault`` (a ``FaultSpec``) is set by the builder; None: nothing changes in flight.
    """

    @property
    def surfaces(self) -> np.ndarray:
        """The surface positions [rad] (aileron, rudder, elevator)."""
        return self.positions

    @surfaces.setter
    def surfaces(self, value) -> None:
        self.positions = value

    surface_min, surface_max = ActuatedInput.input_min, ActuatedInput.input_max
    airframe_surfaces = ActuatedInput.effective


class AircraftPlant(ActuatedPlant):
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
    bandwidth : float
        First-order actuator lag [rad/s] in front of the rate and position limits; 0 = none.
    delay_steps : float
        Transport delay of the command [control steps] in front of the lag; 0 = none.
    """

    def __init__(self, params: ac.AircraftParams, x0, d, substeps: int = 4, bandwidth: float = 0.0,
                 delay_steps: float = 0) -> None:
        super().__init__(params.surface_rate, params.surface_min, params.surface_max, substeps, bandwidth, delay_steps)
        self.x = np.array(x0, dtype=float)
        self.d = np.array(d, dtype=float)
        self._use(params)

    @property
    def airspeed(self) -> float:
        """Airspeed [ft/s]: constant in the 8-state model (the paper's assumption)."""
        return self.params.airspeed

    def step(self, command, dt: float) -> np.ndarray:
        """Apply ``command`` [rad] for ``dt`` seconds; returns the new state."""
        u = self.actuate(command, dt)
        if self.fault_active and self.fault.damaged is not None and self.params is not self.fault.damaged:
            self._use(self.fault.damaged)
        if self._stage_u is not None:
            stage_u = [self.airframe_surfaces(s) for s in self._stage_u] if self.fault_active else self._stage_u
            self.x = np.array(self._rk4(self.x.tolist(), list(self.airframe_surfaces(u.tolist())), self.d.tolist(),
                                        dt, self.substeps, stage_u))
            return self.x
        return self.integrate(self.airframe_surfaces(u), dt)

    def _use(self, params: ac.AircraftParams) -> None:
        self.params = params
        self._rhs = ac._float_rhs(params)
        self._rk4 = ac._float_rk4(params)

    def integrate(self, u, dt: float) -> np.ndarray:
        """Integrate the state over ``dt`` with surface positions ``u`` held (RK4 substeps)."""
        self.x = np.array(self._rk4(self.x.tolist(), list(map(float, u)), self.d.tolist(), dt, self.substeps))
        return self.x
