"""JSBSim's F-16 as a plant: the interface of ``AircraftPlant``, a structure that is not ours.

Surfaces are in deviation from the level trim's (``TrimPoint.surfaces``), the coordinates of the
identified model (its derivatives are deviations from that trim), of the reference's u_r, the
controller's command and every record; the plant adds the trim surfaces before JSBSim sees them,
and its position limits are the F-16's ranges minus the trim. The controller's surfaces pass our
actuator model (``ActuatedPlant``: delay, lag, rate and position limits) and go straight to the
aerodynamics (``jsbsim_f16.direct_model``). JSBSim integrates at
``dt / substeps``; within a control period the surfaces it sees are the actuator's positions at
each JSBSim step's midpoint. The disturbance d (rad/s^2 on p', q', r') is applied as the body
moment I d with the full inertia tensor, so JSBSim's omega' moves by exactly d. Speed is held,
as the paper assumes, by an autothrottle: a PI on airspeed around the trim throttle with a
feed-forward on the load factor (induced drag grows with n^2). Fuel is frozen.

JSBSim timing: ``run()`` integrates with the derivatives of the previous step, then evaluates the
forces, so a surface written before a JSBSim step acts on the state one JSBSim step (``dt /
substeps``, 2.5 ms at 100 Hz and 4 substeps) later than in our RK4.
"""

from __future__ import annotations

import math

import numpy as np

from smrac_ros.aircraft import jsbsim_f16 as J
from smrac_ros.aircraft.identify import TrimPoint, _set_controls, _set_state, _settle
from smrac_ros.aircraft.plant import ActuatedPlant, PlantFailure

COMMAND_PROPERTIES = tuple(f"smrac/{name}-cmd-rad" for name in J.SURFACES)     # where the surfaces are written
GEAR_FORCES = tuple(f"forces/fb{c}-gear-lbs" for c in "xyz")                   # nonzero: the airframe touched the ground
AUTOTHROTTLE_KP = 0.1           # throttle per ft/s of airspeed error
AUTOTHROTTLE_KI = 0.05          # throttle per ft of integrated airspeed error
# With the feed-forward from the turn trim and these gains, V stays within 1.3 ft/s of 900 through
# the paper's turn (f16_smrac, the paper's law; 0.02 / 0.01 gave 5.8 ft/s); the attitude errors do not change.


class JSBSimPlant(ActuatedPlant):
    """The F-16 of JSBSim, stepped with a zero-order-hold surface command.

    Parameters
    ----------
    trim : TrimPoint
        The level trim the run starts from (altitude, airspeed, throttle); commands and limits are
        deviations from its surfaces.
    x0 : array (8,)
        Initial state [phi, theta, psi, p, q, r, alpha, beta] (the reference's, plus errors).
    d : array (3,)
        Constant disturbance on p', q', r' [rad/s^2].
    dt : float
        Control period [s].
    substeps, bandwidth, delay_steps, surface_rate, surface_min, surface_max :
        as ``ActuatedPlant`` (the F-16's ranges and rates are the scenario's defaults).
    throttle_per_n2 : float
        Autothrottle feed-forward, throttle per (n^2 - 1): (turn-trim throttle - level-trim
        throttle) / (n^2 - 1) of the scenario's turn (``identify.sustained_turn``).
    """

    def __init__(self, trim: TrimPoint, x0, d, dt: float, substeps: int = 4, bandwidth: float = 0.0,
                 delay_steps: float = 0, surface_rate=(math.inf,) * 3, surface_min=None, surface_max=None,
                 throttle_per_n2: float = 0.0) -> None:
        lim = np.array([J.STOCK_RANGE[s] for s in J.SURFACES])
        self.trim_surfaces = trim.surfaces
        super().__init__(surface_rate, -lim - self.trim_surfaces if surface_min is None else surface_min,
                         lim - self.trim_surfaces if surface_max is None else surface_max, substeps, bandwidth,
                         delay_steps)
        self.trim = trim
        self.throttle_per_n2 = float(throttle_per_n2)
        self.dt = float(dt)
        self.d = np.array(d, dtype=float)
        self.fdm = J.new_fdm(self.dt / self.substeps)
        x0 = np.array(x0, dtype=float)
        _set_state(self.fdm, trim.altitude_ft, trim.airspeed_fps, x0[6], x0[7], theta=x0[1], phi=x0[0],
                   p=x0[3], q=x0[4], r=x0[5])
        self.fdm["ic/psi-true-rad"] = x0[2]
        _set_controls(self.fdm, 0.0, 0.0, trim.elevator, trim.throttle)
        _settle(self.fdm)
        f = self.fdm
        ixz = f["inertia/ixz-slugs_ft2"]
        # the inertia tensor as JSBSim uses it (its ixz property is the off-diagonal element itself)
        inertia = np.array([[f["inertia/ixx-slugs_ft2"], 0.0, ixz], [0.0, f["inertia/iyy-slugs_ft2"], 0.0],
                            [ixz, 0.0, f["inertia/izz-slugs_ft2"]]])
        self._inertia = inertia
        self._set_moments(self.d)
        self._v_integral = 0.0
        self._psi_last = None
        self._psi_turns = 2 * math.pi * round((x0[2] - f["attitude/psi-rad"]) / (2 * math.pi))   # start at x0's psi
        self.x = self._read()
        self.airspeed = f["velocities/vt-fps"]
        self.throttle = trim.throttle

    def _set_moments(self, accel) -> None:
        """Body moments I accel [lbf ft] on the three disturbance channels (accel in rad/s^2 on p', q', r')."""
        for axis, m in zip(J.DISTURBANCE_AXES, self._inertia @ np.asarray(accel, dtype=float)):
            self.fdm[f"external_reactions/smrac_disturbance_{axis}/magnitude-lbsft"] = float(m)

    def _read(self) -> np.ndarray:
        f = self.fdm
        psi = f["attitude/psi-rad"]                      # JSBSim wraps to [0, 2 pi): unwrap
        if self._psi_last is not None:
            jump = psi - self._psi_last
            if jump > math.pi:
                self._psi_turns -= 2 * math.pi
            elif jump < -math.pi:
                self._psi_turns += 2 * math.pi
        self._psi_last = psi
        return np.array([f["attitude/phi-rad"], f["attitude/theta-rad"], psi + self._psi_turns,
                         f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"],
                         f["aero/alpha-rad"], f["aero/beta-rad"]])

    def _autothrottle(self, dt: float) -> None:
        f = self.fdm
        err = self.trim.airspeed_fps - f["velocities/vt-fps"]
        self._v_integral += err * dt
        n = f["accelerations/Nz"]
        thr = (self.trim.throttle + self.throttle_per_n2 * (n * n - 1.0) + AUTOTHROTTLE_KP * err
               + AUTOTHROTTLE_KI * self._v_integral)
        self.throttle = min(max(thr, 0.0), 1.0)
        if self.throttle != thr:                          # anti-windup: hold the integral at a limit
            self._v_integral -= err * dt
        f["fcs/throttle-cmd-norm"] = self.throttle

    def step(self, command, dt: float) -> np.ndarray:
        """Apply ``command`` [rad, from the trim's surfaces] for ``dt`` seconds (one control period); returns the new state."""
        u = self.actuate(command, dt)
        self._autothrottle(dt)
        f = self.fdm
        if self.fault_active and self.fault.damaged is not None:
            # damage: the identified model's derivative changes as body moments, held over the period
            self._set_moments(self.d + self.fault.damage_accel(self.x, u))
        # the absolute deflections at each JSBSim step's midpoint (all of the period's at once)
        mid = np.asarray(self._stage_u)[1::2] if self._stage_u is not None else np.broadcast_to(u, (self.substeps, 3))
        scaled = self.fault_active and self.fault.scales
        aileron, rudder, elevator = COMMAND_PROPERTIES
        for pos in (mid + self.trim_surfaces).tolist():
            if scaled:       # a fault's lost effectiveness scales the absolute deflection the aerodynamics see
                pos = self.airframe_surfaces(pos)
            f[aileron], f[rudder], f[elevator] = pos
            if not f.run():
                raise PlantFailure("JSBSim stopped the run (FGFDMExec.run returned false)")
        x = self._read()
        if not all(map(math.isfinite, x.tolist())):
            raise PlantFailure(f"JSBSim returned a non-finite state {x.tolist()}")
        contact = [f[name] for name in GEAR_FORCES]
        if any(contact):
            # nothing of the paper's turn touches the ground: the run is over, not a departure to fly through
            raise PlantFailure(f"the airframe touched the ground (ground reactions {max(map(abs, contact)):.0f} lbf; "
                               f"it started at flight.altitude_ft {self.trim.altitude_ft:g}, and nothing holds "
                               f"altitude: the turn descends)")
        self.x = x
        self.airspeed = f["velocities/vt-fps"]
        return self.x
