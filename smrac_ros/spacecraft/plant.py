"""Our own spacecraft plant: the rigid hub (and, optionally, three balanced reaction wheels) by RK4.

State x = [sigma (3), omega (3)] and, with wheels, eta = Omega (3 wheel speeds). The command u is
the body torque [N m] the actuators are asked for. Through the hub's torquer it is clipped to
+-torque_max; through wheels it is the torque the wheels put on the hub, u = -G_s u_s, so the
motor torques are u_s = -G_s^-1 u, clipped to the wheels' limit, and a wheel at its speed limit
gets no more torque in the direction that would pass it (checked at every RK4 step, as Basilisk's
wheels do at every tick). sigma is switched to the short set after
every RK4 step, as Basilisk does.

Wheel equations (balanced wheels, Basilisk's ``BalancedWheels``, the hub inertia I including the
wheels): I_RW omega' = -omega x (I omega + G_s J_s Omega) - G_s u_s + d with I_RW = I - J_s G_s G_s^T,
and J_s Omega' = u_s - J_s G_s^T omega' (Omega the wheel's spin relative to the hub).
"""

from __future__ import annotations

import numpy as np

from smrac_ros.spacecraft import mrp
from smrac_ros.spacecraft.model import SpacecraftParams, rate_inertia, regressor


def rk4_substeps(f, actuate, s, w, W, h: float, substeps: int, short_set):
    """``substeps`` RK4 steps of length ``h`` of the hub (sigma ``s``, omega ``w``) and wheels (``W``):
    ``(s, w, W, the torque of the first step)``. At each step ``actuate(W) -> (torque, motor torques)`` applies
    the limits at the wheels' speeds then, and ``short_set`` switches sigma after it (one member's vectors, or
    N members' rows with the rows' functions)."""
    applied = None
    for j in range(substeps):
        torque, u_s = actuate(W)
        if j == 0:
            applied = torque
        k1 = f(s, w, W, torque, u_s)
        k2 = f(s + 0.5 * h * k1[0], w + 0.5 * h * k1[1], W + 0.5 * h * k1[2], torque, u_s)
        k3 = f(s + 0.5 * h * k2[0], w + 0.5 * h * k2[1], W + 0.5 * h * k2[2], torque, u_s)
        k4 = f(s + h * k3[0], w + h * k3[1], W + h * k3[2], torque, u_s)
        s = short_set(s + h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]))
        w = w + h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        W = W + h / 6.0 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
    return s, w, W, applied


class SpacecraftPlant:
    """RK4 of the hub (and wheels) over one control period, ``substeps`` RK4 steps a period.

    Parameters
    ----------
    truth : SpacecraftParams
        The true inertia, torque limits and wheels.
    x0 : array_like (6,)
        sigma, omega at t = 0.
    d_torque : array_like (3,)
        Constant disturbance torque in body axes [N m].
    substeps : int
    wheel_speeds0 : array_like (3,), optional
        Omega at t = 0 [rad/s] (wheels only).
    """

    def __init__(self, truth: SpacecraftParams, x0, d_torque, substeps: int = 1, wheel_speeds0=None) -> None:
        self.truth = truth
        self.I = np.asarray(truth.inertia, dtype=float)
        self.I_inv = np.linalg.inv(rate_inertia(self.I, truth.wheels))
        self.x = np.array(x0, dtype=float)
        self.x[0:3] = mrp.short_set(self.x[0:3])
        self.d = np.asarray(d_torque, dtype=float)
        self.substeps = int(substeps)
        self.wheels = truth.wheels
        self.Omega = np.zeros(3) if wheel_speeds0 is None else np.array(wheel_speeds0, dtype=float)
        self._no_wheels = np.zeros(3)
        self.applied = np.zeros(3)          # the body torque the actuators put on the hub, last period
        self.motor_torque = np.zeros(3)     # the wheels' motor torques u_s, last period
        self._damage = None                 # (delta_A, delta_B) after a damage fault

    def damage(self, delta_A, delta_B) -> None:
        """From now on omega' gains delta_A g(omega) + delta_B torque (``faults.parameters_fraction``: the
        truth's A and B moved by them)."""
        self._damage = (np.asarray(delta_A, dtype=float), np.asarray(delta_B, dtype=float))

    def _damaged(self, omega_dot, omega, torque):
        if self._damage is None:
            return omega_dot
        dA, dB = self._damage
        return omega_dot + dA @ regressor(omega) + dB @ torque

    @property
    def eta(self) -> np.ndarray:
        return self.Omega.copy() if self.wheels is not None else np.zeros(0)

    def actuate(self, u) -> np.ndarray:
        """The body torque the actuators deliver for the command ``u`` (limits applied)."""
        u = np.asarray(u, dtype=float)
        if self.wheels is None:
            return np.clip(u, -self.truth.torque_max, self.truth.torque_max)
        self.motor_torque = self.wheels.motor_torques(u, self.Omega)
        return -self.wheels.G_s @ self.motor_torque

    def _f(self, sigma, omega, Omega, torque, u_s):
        if self.wheels is None:
            omega_dot = self._damaged(self.I_inv @ (torque + self.d - mrp.cross(omega, self.I @ omega)), omega, torque)
            return mrp.J(sigma) @ omega, omega_dot, self._no_wheels
        w = self.wheels
        h_w = w.G_s @ (w.J_s * Omega)
        omega_dot = self._damaged(self.I_inv @ (torque + self.d - mrp.cross(omega, self.I @ omega + h_w)), omega, torque)
        return mrp.J(sigma) @ omega, omega_dot, u_s / w.J_s - w.G_s.T @ omega_dot

    def step(self, u, dt: float) -> np.ndarray:
        """Advance one control period with the command ``u`` held; returns the new state (6,).

        With wheels the limits are applied at every RK4 step, as Basilisk's wheels do at every tick
        of their task: a wheel that reaches its speed limit within the period stops taking torque
        then. ``applied`` is the body torque the actuators took at the period's start (Basilisk's
        plant reports the same).
        """
        def actuate(W):
            self.Omega = W
            return self.actuate(u), self.motor_torque
        s, w, W, self.applied = rk4_substeps(self._f, actuate, self.x[0:3].copy(), self.x[3:6].copy(), self.Omega.copy(),
                                             dt / self.substeps, self.substeps, mrp.short_set)
        self.x = np.concatenate([s, w])
        self.Omega = W
        return self.x.copy()
