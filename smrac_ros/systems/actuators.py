"""The class's actuators, one per input channel: transport delay, first-order lag, rate and position
limits, and the in-flight faults of an input (lost effectiveness, a stuck channel, damage).

The command path of one channel, in order::

    u_k --[delay: D + f control steps]--> c --[position limits]--> c_lim
        --[first-order lag, bandwidth w, with rate limit]--> delta(t)

A fraction f of a step (``actuators.delay_fraction``) is the first-order (linear-interpolation) fractional
delay, c_k = (1 - f) u_{k-D} + f u_{k-D-1}: the mean over the period of the held commands delayed by
(D + f) dt, so the plant receives each period the impulse the exact delay gives it, and the phase lag at
frequency w is w (D + f) dt to O((w dt)^2) (Laakso et al., IEEE Signal Processing Magazine 13(1), 1996).

The lag is integrated exactly in continuous time while its (delayed) command is held over a
control period::

    delta' = clip(w (c_lim - delta), -rate, rate)

Clamping the lag's input to the position limits keeps delta inside them (a first-order lag never
leaves the hull of its initial value and its input), which is the same as a hard stop at the
output. The plant never acts back on the actuator (no hinge moments), so delta(t) is known in
closed form: a plant that integrates inside the period evaluates it at its RK4 stage times (a
system's own), and a plant that takes a held input (:class:`ActuatedSystemPlant`) gets it piece by
piece.

With ``w = 0`` (an instantaneous actuator, the default) the positions are held over the period
after a per-step rate limit and the position limits.
"""

from __future__ import annotations

import math
from collections import deque
from typing import List, Optional, Sequence

import numpy as np

from smrac_ros.systems.actuator_kernel import actuator_stages


def lag_position(delta0: float, target: float, bandwidth: float, rate: float, tau: float) -> float:
    """Exact solution at time ``tau`` of delta' = clip(bandwidth (target - delta), -rate, rate).

    Parameters
    ----------
    delta0 : float
        Position at tau = 0.
    target : float
        Held (already position-limited) command.
    bandwidth : float
        w > 0 [rad/s].
    rate : float
        Rate limit > 0 [unit/s]; ``math.inf`` for none.
    tau : float
        Elapsed time >= 0 [s].

    Returns
    -------
    float
        delta(tau). While ``|w e| > rate`` the channel moves at the rate limit; then the error
        decays as exp(-w t).
    """
    e0 = target - delta0
    if e0 == 0.0:
        return delta0
    knee = rate / bandwidth                       # |error| below which the lag is linear
    abs_e0 = abs(e0)
    if abs_e0 > knee:
        t1 = (abs_e0 - knee) / rate               # time spent on the rate limit
        sign = 1.0 if e0 > 0 else -1.0
        if tau <= t1:
            return delta0 + sign * rate * tau
        return target - sign * knee * math.exp(-bandwidth * (tau - t1))
    return target - e0 * math.exp(-bandwidth * tau)


class ActuatorModel:
    """Delay, lag and limits of every input channel.

    Parameters
    ----------
    bandwidth : float
        First-order lag bandwidth w [rad/s] of every channel; 0 = instantaneous.
    delay_steps : float
        Pure transport delay of the command, in control steps; 0 = none. Its whole part D is a delay line,
        its fraction f the linear interpolation between the line's two last commands (module docstring).
    rate : sequence of floats
        Rate limits per channel [input unit/s]; ``inf`` = none.
    lo, hi : sequence of floats
        Position limits per channel [input unit].

    Notes
    -----
    The first command is taken as the initial position of every stage (trimmed start): the
    delay line is filled with it, and the lag starts at rest on it.
    """

    def __init__(self, bandwidth: float, delay_steps: float, rate: Sequence[float], lo: Sequence[float],
                 hi: Sequence[float]) -> None:
        self.bandwidth = float(bandwidth)
        self.delay_steps = int(math.floor(delay_steps + 1e-9))          # D (a whole step within rounding)
        self.delay_fraction = max(0.0, float(delay_steps) - self.delay_steps)      # f
        if self.delay_fraction < 1e-9:
            self.delay_fraction = 0.0
        self.rate = [float(v) for v in rate]
        self.lo = [float(v) for v in lo]
        self.hi = [float(v) for v in hi]
        self._line: deque = deque()

    @property
    def lagged(self) -> bool:
        """True when the positions move continuously inside a period (w > 0)."""
        return self.bandwidth > 0.0

    def delayed(self, command: Sequence[float]) -> List[float]:
        """Push ``command`` into the delay line; returns the command that acts now."""
        cmd = [float(c) for c in command]
        f = self.delay_fraction
        if self.delay_steps == 0 and f == 0.0:
            return cmd
        if not self._line:
            self._line.extend([cmd] * (self.delay_steps + (1 if f else 0)))
        self._line.append(cmd)
        older = self._line.popleft()              # u_{k-D-1} with a fraction, else u_{k-D}
        if f == 0.0:
            return older
        newer = self._line[0]                     # u_{k-D}
        return [(1.0 - f) * b + f * a for a, b in zip(older, newer)]

    def limited(self, command: Sequence[float]) -> List[float]:
        """The command clamped to the position limits."""
        return [min(max(c, a), b) for c, a, b in zip(command, self.lo, self.hi)]


class InputFault:
    """What changes in flight from the period that starts at step ``step`` on (``faults.*``).

    Parameters
    ----------
    step : int
        First control period with the fault (t_k >= ``faults.time_s``).
    effectiveness : sequence of floats
        Fraction of each input's effect left: the plant gets ``effectiveness * position`` while the
        input's sensors still read the position.
    stuck : int or None
        Index of an input frozen at its position when the fault happens.
    delta_A, delta_B : ndarray, optional
        Damage: the truth's A and B move by these (``plant.damage(delta_A, delta_B)`` at the fault).
    """

    def __init__(self, step: int, effectiveness: Sequence[float], stuck: Optional[int] = None,
                 delta_A=None, delta_B=None) -> None:
        self.step, self.effectiveness, self.stuck = int(step), tuple(float(e) for e in effectiveness), stuck
        self.delta_A, self.delta_B = delta_A, delta_B

    @property
    def scales(self) -> bool:
        return any(e != 1.0 for e in self.effectiveness)


class ActuatedInput:
    """A plant's input channels behind :class:`ActuatorModel` (delay, lag, limits) and their faults.

    Parameters
    ----------
    rate, lo, hi : array (n,)
        Rate limits [unit/s] and position limits [unit] per channel (inf = none).
    substeps : int
        RK4 substeps of the plant per control period (where a lagged actuator is sampled).
    bandwidth, delay_steps : as :class:`ActuatorModel`.

    ``fault`` (an :class:`InputFault` or the system's own with ``step``, ``effectiveness``,
    ``stuck`` and ``scales``) is set by the builder; None: nothing changes in flight. So is ``gain``
    (``actuators.gain``, one per channel): the actuators are commanded that times the law's command, in
    front of everything else; None: 1 each.
    """

    def __init__(self, rate, lo, hi, substeps: int, bandwidth: float, delay_steps: int) -> None:
        self.substeps = int(substeps)
        self._limits = [list(map(float, v)) for v in (rate, lo, hi)]
        self.positions = np.zeros(len(self._limits[0]))          # the actuators' positions
        self.actuator = ActuatorModel(bandwidth, delay_steps, *self._limits)
        self._lagged = self.actuator.lagged
        self._delayed = self.actuator.delay_steps > 0 or self.actuator.delay_fraction > 0.0
        self._stage_times = [j * 0.5 / self.substeps for j in range(2 * self.substeps + 1)]   # x dt
        self._stage_u = None          # lagged actuator: positions at the RK4 stage times of the period
        self._lag_rows = None         # (dt, bandwidth, rate, stage times) as the compiled lag takes them
        self._first = True
        self.fault = None
        self.gain = None
        self._period = 0              # control periods actuated so far
        self._stuck_at = None

    @property
    def fault_active(self) -> bool:
        """True from the fault's first period on (during and after ``actuate`` of that period)."""
        return self.fault is not None and self._period > self.fault.step

    def effective(self, u):
        """What the plant gets of positions ``u``: each input's effectiveness after a fault."""
        if self.fault_active and self.fault.scales:
            return [float(v) * e for v, e in zip(u, self.fault.effectiveness)]
        return u

    @property
    def input_min(self) -> list:
        """Position limits of the channels."""
        return self._limits[1]

    @property
    def input_max(self) -> list:
        return self._limits[2]

    def actuate(self, command, dt: float) -> np.ndarray:
        """Move the actuators over the next period; returns the positions at its end.

        Instantaneous actuator (bandwidth 0): the positions are held over the period, rate-limited
        per step, then position-limited. Lagged: they follow ``ActuatorModel`` continuously, and
        the positions at the RK4 stage times are kept for the plant's step. The command passes the
        transport delay first. The first command is taken as the initial position (trimmed start).
        """
        self._period += 1
        if self.fault_active and self.fault.stuck is not None and self._stuck_at is None:
            self._stuck_at = float(self.positions[self.fault.stuck])     # where it was when the fault came
        positions = self._move(command, dt)
        if self._stuck_at is not None:
            i = self.fault.stuck
            positions[i] = self._stuck_at
            if self._stage_u is not None:
                self._stage_u = [[self._stuck_at if j == i else v for j, v in enumerate(s)] for s in self._stage_u]
        return positions

    def _move(self, command, dt: float) -> np.ndarray:
        act = self.actuator
        if self.gain is not None:
            command = [g * float(c) for g, c in zip(self.gain, command)]
        cmd = act.delayed(command) if self._delayed else [float(c) for c in command]
        if self._lagged:
            if self._first:
                start = act.limited(cmd)
                self._first = False
            else:
                start = self.positions.tolist()
            # lag_position at the stage times, compiled (the same, operation for operation): ~50 us in floats
            if self._lag_rows is None or self._lag_rows[0] != dt:
                self._lag_rows = (dt, np.array([act.bandwidth]), np.array([act.rate]),
                                  np.array([s * dt for s in self._stage_times]))
            _, bandwidth, rate, tau = self._lag_rows
            target = np.array([act.limited(cmd)])
            stages = actuator_stages(np.array([start], dtype=float), target, target, bandwidth, rate, tau)
            self._stage_u = stages[:, 0]
            self.positions = self._stage_u[-1].copy()
            return self.positions
        # per channel in floats (np.clip costs more than the whole limit logic on 3 values)
        rate, lo, hi = self._limits
        if self._first:
            target = cmd
            self._first = False
        else:
            target = [s + min(max(c - s, -rt * dt), rt * dt) for c, s, rt in zip(cmd, self.positions.tolist(), rate)]
        self.positions = np.array([min(max(t, a), b) for t, a, b in zip(target, lo, hi)])
        return self.positions


class ActuatedSystemPlant(ActuatedInput):
    """A system's own plant (``step(u, dt)`` with ``u`` held) behind the class's actuators and faults.

    An instantaneous actuator holds its positions over the period: one plant step. A lagged one
    moves inside it: the period is flown in ``substeps`` pieces, each with the exact mean of the
    lag's position over the piece (Simpson's rule on its start, middle and end, stage times the
    actuator already computes), so the impulse the plant receives is the lag's to O(h^4).
    ``applied`` is where the actuators are (what their sensors read); the plant gets them through
    the faults' effectiveness. Damage calls ``plant.damage(delta_A, delta_B)`` once, at the fault.

    Parameters
    ----------
    plant : object
        The system's plant (``step``, ``eta``; ``damage`` for ``faults.parameters_fraction``).
    rate, lo, hi, substeps, bandwidth, delay_steps : as :class:`ActuatedInput`.
    fault : InputFault, optional
    """

    def __init__(self, plant, rate, lo, hi, substeps: int, bandwidth: float, delay_steps: int,
                 fault: Optional[InputFault] = None) -> None:
        super().__init__(rate, lo, hi, substeps, bandwidth, delay_steps)
        self.plant, self.fault = plant, fault
        self._damaged = False

    @property
    def eta(self):
        return self.plant.eta

    @property
    def applied(self) -> np.ndarray:
        return self.positions

    u_min, u_max = ActuatedInput.input_min, ActuatedInput.input_max      # what /diagnostics reports a channel on

    def step(self, u, dt: float) -> np.ndarray:
        positions = self.actuate(u, dt)
        if self.fault_active and self.fault.delta_A is not None and not self._damaged:
            self.plant.damage(self.fault.delta_A, self.fault.delta_B)
            self._damaged = True
        if self._stage_u is None:
            return self.plant.step(np.array(self.effective(positions.tolist()), dtype=float), dt)
        h, s = dt / self.substeps, self._stage_u
        for j in range(self.substeps):
            mean = [(a + 4.0 * m + b) / 6.0 for a, m, b in zip(s[2 * j], s[2 * j + 1], s[2 * j + 2])]
            x = self.plant.step(np.array(self.effective(mean), dtype=float), h)
        return x

    def last_command(self, u, dt: float) -> None:
        """The command stamped at the end of the run: the actuators take it (no step follows)."""
        self.actuate(u, dt)

