"""Surface actuators: transport delay, first-order lag, rate and position limits.

The command path of one surface, in order::

    u_k --[delay: D control steps]--> c --[position limits]--> c_lim
        --[first-order lag, bandwidth w, with rate limit]--> delta(t)

The lag is integrated exactly in continuous time while its (delayed) command is held over a
control period::

    delta' = clip(w (c_lim - delta), -rate, rate)

Clamping the lag's input to the position limits keeps delta inside them (a first-order lag never
leaves the hull of its initial value and its input), which is the same as a hard stop at the
output. The airframe never acts back on the actuator (no hinge moments), so delta(t) is known in
closed form and the plant's RK4 evaluates it at its stage times: the airframe integration stays
4th-order accurate with a time-varying surface inside the period.

With ``w = 0`` (an instantaneous actuator, today's default) the surfaces are held over the period
after a per-step rate limit and the position limits, exactly as before (``AircraftPlant``).
"""

from __future__ import annotations

import math
from collections import deque
from typing import List, Sequence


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
        delta(tau). While ``|w e| > rate`` the surface moves at the rate limit; then the error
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
    """Delay, lag and limits of the three surfaces (aileron, rudder, elevator).

    Parameters
    ----------
    bandwidth : float
        First-order lag bandwidth w [rad/s] of every surface; 0 = instantaneous.
    delay_steps : int
        Pure transport delay of the command, in control steps; 0 = none.
    rate : sequence of 3 floats
        Rate limits [rad/s]; ``inf`` = none.
    lo, hi : sequence of 3 floats
        Position limits [rad].

    Notes
    -----
    The first command is taken as the initial position of every stage (trimmed start): the
    delay line is filled with it, and the lag starts at rest on it.
    """

    def __init__(self, bandwidth: float, delay_steps: int, rate: Sequence[float], lo: Sequence[float],
                 hi: Sequence[float]) -> None:
        self.bandwidth = float(bandwidth)
        self.delay_steps = int(delay_steps)
        self.rate = [float(v) for v in rate]
        self.lo = [float(v) for v in lo]
        self.hi = [float(v) for v in hi]
        self._line: deque = deque()

    @property
    def lagged(self) -> bool:
        """True when the surfaces move continuously inside a period (w > 0)."""
        return self.bandwidth > 0.0

    def delayed(self, command: Sequence[float]) -> List[float]:
        """Push ``command`` into the delay line; returns the command that acts now."""
        cmd = [float(c) for c in command]
        if self.delay_steps == 0:
            return cmd
        if not self._line:
            self._line.extend([cmd] * self.delay_steps)
        self._line.append(cmd)
        return self._line.popleft()

    def limited(self, command: Sequence[float]) -> List[float]:
        """The command clamped to the position limits."""
        return [min(max(c, a), b) for c, a, b in zip(command, self.lo, self.hi)]

    def trajectory(self, delta0: Sequence[float], command: Sequence[float], times: Sequence[float]) -> List[List[float]]:
        """Positions of the lagged surfaces at ``times`` after the start of the period.

        ``command`` is the delayed command; it is position-limited here.
        """
        target = self.limited(command)
        w = self.bandwidth
        return [[lag_position(d, c, w, rt, tau) for d, c, rt in zip(delta0, target, self.rate)] for tau in times]
