"""The class's actuators over a leading member axis, compiled: the positions of N members' channels at the
RK4 stage times of a period (``actuators.lag_position``, operation for operation), what a batch of members
(a system's own stacked plants, and the class's actuators around any, ``smrac_ros.systems.batch_hardware``) moves its
actuators with.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _lag_position(delta0, target, bandwidth, rate, tau, decay):
    """``actuators.lag_position``, operation for operation; ``decay`` is its exp(-bandwidth tau)."""
    e0 = target - delta0
    if e0 == 0.0:
        return delta0
    knee = rate / bandwidth
    abs_e0 = abs(e0)
    if abs_e0 > knee:
        t1 = (abs_e0 - knee) / rate
        sign = 1.0 if e0 > 0 else -1.0
        if tau <= t1:
            return delta0 + sign * rate * tau
        return target - sign * knee * math.exp(-bandwidth * (tau - t1))
    return target - e0 * decay


@njit(cache=True, nogil=True)
def actuator_stages(start, target, held, bandwidth, rate, tau):
    """Input positions (S, N, n) at the stage times ``tau`` (S,) of one period.

    A member with ``bandwidth`` > 0 follows ``lag_position`` from ``start`` to ``target``; one with
    an instantaneous actuator holds ``held`` over the period.
    """
    n, stages = start.shape[0], tau.shape[0]
    out = np.empty((stages, n, start.shape[1]))
    decay = np.empty(stages)
    for m in range(n):
        w = bandwidth[m]
        if w > 0:
            for s in range(stages):       # shared by the channels off their rate limits
                decay[s] = math.exp(-w * tau[s])
        for j in range(start.shape[1]):
            for s in range(stages):
                out[s, m, j] = (_lag_position(start[m, j], target[m, j], w, rate[m, j], tau[s], decay[s]) if w > 0
                                else held[m, j])
    return out


def push_delay_line(line, u, k: int, delay, fraction=None):
    """``ActuatorModel.delayed`` of N members over the ring buffer ``line`` (N, L, n), updated in place: the
    command u (N, n) of period k goes in (the first fills the line: a trimmed start) and the command that acts
    now comes out, u_{k-D} of each member's D = ``delay``, or with ``fraction`` f (None: none has one)
    (1 - f) u_{k-D} + f u_{k-D-1}. L must exceed the longest delay (by two with a fraction)."""
    if k == 0:
        line[:] = u[:, None, :]
    members, L = np.arange(line.shape[0]), line.shape[1]
    line[:, k % L] = u
    cmd = line[members, np.maximum(k - delay, 0) % L]
    if fraction is not None:
        older = line[members, np.maximum(k - delay - 1, 0) % L]
        f = fraction[:, None]
        cmd = np.where(f > 0, (1.0 - f) * cmd + f * older, cmd)
    return cmd
