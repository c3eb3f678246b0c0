"""Basilisk (AVS Lab's astrodynamics framework, PyPI ``bsk``) as the spacecraft's plant and as the
source of its baseline attitude laws. Imported only when asked for: without ``bsk`` everything
else works, and asking for it raises ``BasiliskMissing`` naming the package.

- ``BasiliskPlant``: Basilisk's ``Spacecraft`` hub with an ``ExtForceTorque`` effector (the torquer
  and the disturbance) and, with ``spacecraft.wheels``, three balanced reaction wheels
  (``ReactionWheelStateEffector`` from ``simIncludeRW.rwFactory``, their motor torques the command),
  stepped one control period at a time: write the command, step the simulation to (k + 1) dt_ns
  (absolute, integer ns), read ``sigma_BN``, ``omega_BN_B`` and the wheel speeds. The effectors run
  at a higher task priority than the hub, so the command written before period k acts over
  [t_k, t_k+1].
- ``BasiliskBaseline``: Basilisk's own flight-software laws called each period in our loop
  (``SelfInit``, ``Reset``, then ``UpdateState(t_ns)``): ``attTrackingError`` on our reference and
  the measured state, then ``mrpFeedback`` (with its integral term when Ki > 0) or ``mrpSteering``
  followed by ``rateServoFullNonlinear``.

Every message a plant or a law creates is an attribute of it: a stand-alone message collected while
still subscribed leaves its readers on freed memory (Basilisk issues #676, #295).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Optional

import numpy as np

from smrac_ros.errors import SetupError
from smrac_ros.spacecraft import mrp
from smrac_ros.spacecraft import model as scm
from smrac_ros.spacecraft.model import SpacecraftParams
from smrac_ros.spacecraft.reference import AttitudeSample


class BasiliskMissing(SetupError, ImportError):
    """plant.backend basilisk (or a Basilisk baseline) without the ``bsk`` package installed (the tools
    print its one line and exit 1, as for any :class:`smrac_ros.errors.SetupError`)."""


def _basilisk():
    try:
        from Basilisk.architecture import bskLogging, messaging
        from Basilisk.utilities import SimulationBaseClass
    except ImportError as exc:
        raise BasiliskMissing("plant.backend basilisk needs the Python package 'bsk' (Basilisk 2.12.1: "
                              "pip install bsk==2.12.1; requirements.txt pins it)") from exc
    # bskLogging's default level is DEBUG, with warnings on stdout: keep Basilisk quiet unless it errs
    bskLogging.setDefaultLogLevel(bskLogging.BSK_ERROR)
    return SimulationBaseClass, messaging


def _flat(M) -> list:
    return [float(v) for v in np.asarray(M, dtype=float).reshape(-1)]


def _col(v) -> list:
    return [[float(a)] for a in v]


class BasiliskPlant:
    """Basilisk's ``Spacecraft`` hub as the plant (same interface as ``SpacecraftPlant``).

    Parameters
    ----------
    truth : SpacecraftParams
        Its inertia is the hub's ``IHubPntBc_B`` (center of mass at B; balanced wheels add no mass
        properties, so it includes the wheels, as our model's); ``torque_max`` clips the external
        torque. With ``truth.wheels`` the command is the body torque asked of the wheels, u = -G_s u_s:
        the motor torques u_s = -G_s^-1 u within the wheels' torque limit, and none that would spin
        a wheel at its speed limit further (``Wheels.motor_torques``). Basilisk's effector itself
        withholds the torque of a wheel that reaches the limit at a tick inside the period;
        ``SpacecraftPlant`` applies the rule at every RK4 step to match (equal to round-off,
        ``test_spacecraft_basilisk.py``).
    x0 : array_like (6,)
        sigma_BN, omega_BN_B at t = 0.
    d_torque : array_like (3,)
        The constant disturbance, written into the same external-torque effector [N m].
    dt : float
        Control period [s].
    substeps : int
        RK4 steps of Basilisk's integrator per period (its task rate is substeps / dt).
    """

    whole_periods = True        # its task rate is fixed at construction: it steps control periods, never a part of one

    def __init__(self, truth: SpacecraftParams, x0, d_torque, dt: float, substeps: int = 1,
                 wheel_speeds0=None) -> None:
        SimulationBaseClass, messaging = _basilisk()
        from Basilisk.simulation import extForceTorque, spacecraft
        self.truth = truth
        self.wheels = truth.wheels
        self.d = np.asarray(d_torque, dtype=float)
        self.dt_ns = int(round(dt * 1e9))
        if self.dt_ns % int(substeps):
            raise ValueError(f"scenario.plant_substeps: {substeps} does not divide the period of {self.dt_ns} ns")
        self.sim = SimulationBaseClass.SimBaseClass()
        process = self.sim.CreateNewProcess("plant")
        process.addTask(self.sim.CreateNewTask("dynamics", self.dt_ns // int(substeps)))
        self.hub = spacecraft.Spacecraft()
        self.hub.ModelTag = "smrac_hub"
        self.hub.hub.mHub = 750.0                      # the attitude motion does not depend on it
        self.hub.hub.r_BcB_B = _col(np.zeros(3))
        self.hub.hub.IHubPntBc_B = np.asarray(truth.inertia, dtype=float).tolist()
        sigma0 = mrp.short_set(np.asarray(x0[0:3], dtype=float))
        self.hub.hub.sigma_BNInit = _col(sigma0)
        self.hub.hub.omega_BN_BInit = _col(x0[3:6])
        self.ext = extForceTorque.ExtForceTorque()
        self.ext.ModelTag = "smrac_torque"
        self.hub.addDynamicEffector(self.ext)
        self._torque_payload = messaging.CmdTorqueBodyMsgPayload()
        self._torque_payload.torqueRequestBody = _flat(self.d)
        self._torque_msg = messaging.CmdTorqueBodyMsg().write(self._torque_payload)
        self.ext.cmdTorqueInMsg.subscribeTo(self._torque_msg)
        self.sim.AddModelToTask("dynamics", self.ext, 2)          # before the hub: no extra delay
        self.Omega = np.zeros(3) if wheel_speeds0 is None else np.array(wheel_speeds0, dtype=float)
        if self.wheels is not None:
            self._add_wheels(messaging)
        self.sim.AddModelToTask("dynamics", self.hub, 1)
        self.sim.InitializeSimulation()
        self.k = 0
        self.x = np.concatenate([sigma0, np.asarray(x0[3:6], dtype=float)])
        self.applied = np.zeros(3)
        self.motor_torque = np.zeros(3)

    def _add_wheels(self, messaging) -> None:
        """Three balanced wheels (spin axes the columns of G_s) through Basilisk's own factory."""
        from Basilisk.simulation import reactionWheelStateEffector
        from Basilisk.utilities import simIncludeRW
        w = self.wheels
        rpm = 2.0 * np.pi / 60.0
        # every argument a float of the factory's types: it prints and calls exit(1) on a wrong one
        self._rw_factory = simIncludeRW.rwFactory()
        for j in range(3):
            self._rw_factory.create("custom", [float(v) for v in w.G_s[:, j]], Omega=float(self.Omega[j] / rpm),
                                    Js=float(w.J_s), u_max=float(w.torque_max), Omega_max=float(w.speed_max / rpm),
                                    RWModel=messaging.BalancedWheels, useMaxTorque=True, label=f"rw{j + 1}")
        self.rw = reactionWheelStateEffector.ReactionWheelStateEffector()
        self._rw_factory.addToSpacecraft("smrac_wheels", self.rw, self.hub)
        self._rw_payload = messaging.ArrayMotorTorqueMsgPayload()
        self._rw_payload.motorTorque = [0.0] * messaging.MAX_EFF_CNT
        self._rw_msg = messaging.ArrayMotorTorqueMsg().write(self._rw_payload)
        self.rw.rwMotorCmdInMsg.subscribeTo(self._rw_msg)
        self.sim.AddModelToTask("dynamics", self.rw, 2)           # before the hub, as the torquer

    @property
    def eta(self) -> np.ndarray:
        return self.Omega.copy() if self.wheels is not None else np.zeros(0)

    def step(self, u, dt: Optional[float] = None) -> np.ndarray:
        """One control period with the body-torque command ``u`` held; returns sigma, omega (6,)."""
        u = np.asarray(u, dtype=float)
        if self.wheels is None:
            torque = np.clip(u, -self.truth.torque_max, self.truth.torque_max)
            self._torque_payload.torqueRequestBody = _flat(torque + self.d)
            self._torque_msg.write(self._torque_payload)
        else:
            self.motor_torque = self.wheels.motor_torques(u, self.Omega)
            torque = -self.wheels.G_s @ self.motor_torque
            self._rw_payload.motorTorque = _flat(self.motor_torque) + [0.0] * (len(self._rw_payload.motorTorque) - 3)
            self._rw_msg.write(self._rw_payload)
        self.applied = torque
        self.k += 1
        # ExecuteSimulation's loop, with no events and no progress bar (none are set here), is this one
        # call; the loop's Python costs as much as the period's integration (measured: 1.6 -> 1.0 ms/period)
        self.sim.TotalSim.StepUntilStop(self.k * self.dt_ns, -1)
        state = self.hub.scStateOutMsg.read()
        self.x = np.concatenate([np.asarray(state.sigma_BN, dtype=float), np.asarray(state.omega_BN_B, dtype=float)])
        if self.wheels is not None:
            self.Omega = np.asarray(self.rw.rwSpeedOutMsg.read().wheelSpeeds[:3], dtype=float)
        return self.x.copy()


class BasiliskBaseline:
    """Basilisk's attitude laws, one period at a time, on our reference and the measured state.

    Parameters
    ----------
    law : {"mrp_feedback", "mrp_steering"}
    known : SpacecraftParams
        The inertia the law is told (``VehicleConfigMsg``: the same 30 %-wrong model SMRAC starts from).
    dt : float
        Control period [s].
    K, P, Ki, integral_limit : float
        ``mrpFeedback``'s gains (Ki <= 0: no integral term).
    K1, K3, omega_max, servo_Ki, servo_P, servo_integral_limit : float
        ``mrpSteering``'s and ``rateServoFullNonlinear``'s (a limit of 0: Basilisk's examples' 0.2 / Ki).
    """

    def __init__(self, law: str, known: SpacecraftParams, dt: float, K: float = 3.5, P: float = 30.0,
                 Ki: float = 0.0002, integral_limit: float = 0.0, K1: float = 0.05, K3: float = 0.75,
                 omega_max: float = np.radians(1.0), servo_Ki: float = 5.0, servo_P: float = 150.0,
                 servo_integral_limit: float = 0.0) -> None:
        if law not in ("mrp_feedback", "mrp_steering"):
            raise ValueError(f"controller.law: 'mrp_feedback' or 'mrp_steering', got {law!r}")
        _, messaging = _basilisk()
        from Basilisk.fswAlgorithms import attTrackingError
        self.dt_ns = int(round(dt * 1e9))
        w = known.wheels
        self.torque_max = known.body_torque_limit         # the torquer's, or the wheels' (as SMRAC's limit)
        self._nav = messaging.NavAttMsgPayload()
        self._nav_msg = messaging.NavAttMsg().write(self._nav)
        self._ref = messaging.AttRefMsgPayload()
        self._ref_msg = messaging.AttRefMsg().write(self._ref)
        self._veh = messaging.VehicleConfigMsgPayload()
        self._veh.ISCPntB_B = _flat(known.inertia)
        self._veh_msg = messaging.VehicleConfigMsg().write(self._veh)
        self.tracking = attTrackingError.attTrackingError()
        self.tracking.attNavInMsg.subscribeTo(self._nav_msg)
        self.tracking.attRefInMsg.subscribeTo(self._ref_msg)
        self.modules = [self.tracking]
        if law == "mrp_feedback":
            from Basilisk.fswAlgorithms import mrpFeedback
            self.feedback = mrpFeedback.mrpFeedback()
            self.feedback.K, self.feedback.P, self.feedback.Ki = float(K), float(P), float(Ki) if Ki > 0 else -1.0
            # Basilisk's examples bound the integral at 2 / Ki * 0.1 (a 0.2 N m feedback torque)
            self.feedback.integralLimit = float(integral_limit) if integral_limit > 0 else (0.2 / Ki if Ki > 0 else 0.0)
            self.feedback.guidInMsg.subscribeTo(self.tracking.attGuidOutMsg)
            self.feedback.vehConfigInMsg.subscribeTo(self._veh_msg)
            self.out = self.feedback.cmdTorqueOutMsg
            self.modules.append(self.feedback)
        else:
            from Basilisk.fswAlgorithms import mrpSteering, rateServoFullNonlinear
            self.steering = mrpSteering.mrpSteering()
            self.steering.K1, self.steering.K3, self.steering.omega_max = float(K1), float(K3), float(omega_max)
            self.steering.guidInMsg.subscribeTo(self.tracking.attGuidOutMsg)
            self.servo = rateServoFullNonlinear.rateServoFullNonlinear()
            self.servo.Ki, self.servo.P = float(servo_Ki), float(servo_P)
            self.servo.integralLimit = (float(servo_integral_limit) if servo_integral_limit > 0
                                        else (0.2 / servo_Ki if servo_Ki > 0 else 0.0))
            self.servo.guidInMsg.subscribeTo(self.tracking.attGuidOutMsg)
            self.servo.vehConfigInMsg.subscribeTo(self._veh_msg)
            self.servo.rateSteeringInMsg.subscribeTo(self.steering.rateCmdOutMsg)
            self.out = self.servo.cmdTorqueOutMsg
            self.modules += [self.steering, self.servo]
        self._speeds_msg = None
        if w is not None:
            self._wire_wheels(messaging, w, self.feedback if law == "mrp_feedback" else self.servo)
        for m in self.modules:
            m.SelfInit()
        self._reset = False
        self.k = 0
        # what the loop records as the law's model: the known one, which these laws never change
        self.estimates = SimpleNamespace(A_hat=scm.a_matrix(known.inertia), B_hat=scm.b_matrix(known.inertia))

    def _wire_wheels(self, messaging, w, module) -> None:
        """The wheel-aware form of ``module`` (mrpFeedback or the rate servo): the wheels' axes, spin
        inertias and limits, and their measured speeds each period (the gyroscopic term of h_s)."""
        config = messaging.RWArrayConfigMsgPayload()
        config.numRW = 3
        gs = [0.0] * (3 * messaging.MAX_EFF_CNT)
        gs[:9] = _flat(np.asarray(w.G_s, dtype=float).T)          # wheel by wheel, its spin axis in B
        config.GsMatrix_B = gs
        config.JsList = [float(w.J_s)] * 3 + [0.0] * (messaging.MAX_EFF_CNT - 3)
        config.uMax = [float(w.torque_max)] * 3 + [0.0] * (messaging.MAX_EFF_CNT - 3)
        self._rw_config = config
        self._rw_config_msg = messaging.RWArrayConfigMsg().write(config)
        self._speeds = messaging.RWSpeedMsgPayload()
        self._speeds_msg = messaging.RWSpeedMsg().write(self._speeds)
        module.rwParamsInMsg.subscribeTo(self._rw_config_msg)
        module.rwSpeedsInMsg.subscribeTo(self._speeds_msg)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """Nothing to learn: the integral terms live in Basilisk's modules and advance in ``command``."""

    def command(self, x, eta, ref: AttitudeSample) -> np.ndarray:
        """The body torque [N m] for period k (its messages stamped k dt_ns) from the measured
        ``x`` = sigma_BN, omega_BN_B (6,) and, with wheels, their speeds ``eta`` [rad/s]."""
        sigma_BN, omega_BN_B = x[0:3], x[3:6]
        t_ns = self.k * self.dt_ns
        if self._speeds_msg is not None:
            self._speeds.wheelSpeeds = _flat(eta) + [0.0] * (len(self._speeds.wheelSpeeds) - len(eta))
            self._speeds_msg.write(self._speeds, t_ns)
        self._nav.sigma_BN, self._nav.omega_BN_B = _flat(sigma_BN), _flat(omega_BN_B)
        self._nav.timeTag = t_ns * 1e-9
        self._nav_msg.write(self._nav, t_ns)
        RN = mrp.dcm(ref.sigma_r)
        self._ref.sigma_RN = _flat(ref.sigma_r)
        self._ref.omega_RN_N = _flat(RN.T @ ref.omega_r)            # R components -> N components
        self._ref.domega_RN_N = _flat(RN.T @ ref.omega_r_dot)       # (omega_RN is constant in direction
        self._ref_msg.write(self._ref, t_ns)                        #  in both frames on a fixed axis)
        if not self._reset:
            for m in self.modules:
                m.Reset(t_ns)
            self._reset = True
        for m in self.modules:
            m.UpdateState(t_ns)
        self.k += 1
        u = np.asarray(self.out.read().torqueRequestBody, dtype=float)
        return np.clip(u, -self.torque_max, self.torque_max)
