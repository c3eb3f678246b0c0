"""The class's actuators, faults and sensors over a leading member axis, for the class's batch engine
(``smrac_ros.systems.batch``): :class:`ActuatedPlants` is N members' ``actuators.ActuatedSystemPlant``
around their stacked plant, :class:`SensorRows` N members' ``sensors.ClassSensors``. A member without
them (every key at its default, so ``hardware.equip`` put none around it) passes through untouched,
as in the loop. Each is the one-member code's arithmetic, row by row (tests hold a batch to the loop
to 1e-9).
"""

from __future__ import annotations

import numpy as np

from smrac_ros.systems.actuator_kernel import actuator_stages, push_delay_line
from smrac_ros.systems.actuators import ActuatedSystemPlant
from smrac_ros.systems.sensors import NOISE_BLOCK


def actuated(plant) -> bool:
    """True when ``plant`` is the class's actuators around a system's plant."""
    return isinstance(plant, ActuatedSystemPlant)


def lag_mix(plants) -> bool:
    """True when some members' actuators lag and some do not: they cannot share the plant's steps (a lagged
    period is flown in pieces)."""
    lagged = {actuated(p) and p.actuator.lagged for p in plants}
    return len(lagged) > 1


class ActuatedPlants:
    """N members' actuators (delay, lag, rate and position limits) and input faults (effectiveness, a stuck
    channel, damage) around their stacked plant ``inner`` (``ActuatedSystemPlant.step``, member by member).

    Parameters
    ----------
    plants : sequence
        Each member's plant as built: an ``ActuatedSystemPlant`` or the system's bare plant.
    inner : object
        The members' bare plants stacked (``System.stack_plants``; ``damage_rows`` for a damage fault).
    """

    def __init__(self, plants, inner) -> None:
        plants = list(plants)
        self.inner = inner
        N, n = len(plants), inner.applied.shape[1]
        self.wrapped = np.array([actuated(p) for p in plants])
        w = [p if actuated(p) else None for p in plants]
        inf = np.full(n, np.inf)
        self.rate = np.stack([np.asarray(p._limits[0], float) if p else inf for p in w])
        self.lo = np.stack([np.asarray(p._limits[1], float) if p else -inf for p in w])
        self.hi = np.stack([np.asarray(p._limits[2], float) if p else inf for p in w])
        self.bandwidth = np.array([p.actuator.bandwidth if p else 0.0 for p in w])
        self.gain = np.stack([np.asarray(p.gain, float) if p and p.gain is not None else np.ones(n) for p in w])
        self.any_gain = bool((self.gain != 1.0).any())
        self.delay = np.array([p.actuator.delay_steps if p else 0 for p in w], dtype=int)
        self.fraction = np.array([p.actuator.delay_fraction if p else 0.0 for p in w])     # the fractional delay
        self.fractional = bool((self.fraction > 0).any())
        self.lagged = bool((self.bandwidth > 0).any())
        self.substeps = next(p.substeps for p in w if p) if self.wrapped.any() else 1
        self.line = np.zeros((N, int(self.delay.max()) + 1 + self.fractional, n))
        faults = [p.fault if p else None for p in w]
        never = np.iinfo(np.int64).max
        self.fault_step = np.array([f.step if f is not None else never for f in faults])
        self.effectiveness = np.stack([np.asarray(f.effectiveness, float) if f is not None else np.ones(n) for f in faults])
        self.stuck = np.array([f.stuck if f is not None and f.stuck is not None else -1 for f in faults])
        self.damage = [(f.delta_A, f.delta_B) if f is not None and f.delta_A is not None else None for f in faults]
        self.stuck_at = np.full(N, np.nan)
        self.damaged = np.zeros(N, dtype=bool)
        self.positions = np.zeros((N, n))
        self.k = 0                                  # periods actuated so far

    @property
    def eta(self):
        return self.inner.eta

    @property
    def applied(self) -> np.ndarray:
        """Where the actuators are (the bare plant's own input for a member without them)."""
        return np.where(self.wrapped[:, None], self.positions, self.inner.applied)

    def reset_rows(self, rows) -> None:
        self.inner.reset_rows(rows)

    def _actuate(self, u, dt: float):
        """``ActuatedInput.actuate`` of every member: (positions at the period's end, the stage positions or None)."""
        k, self.k = self.k, self.k + 1
        if self.any_gain:
            u = u * self.gain
        active = k >= self.fault_step
        starting = np.flatnonzero(active & (self.stuck >= 0) & np.isnan(self.stuck_at))
        self.stuck_at[starting] = self.positions[starting, self.stuck[starting]]     # where it was when the fault came
        cmd = push_delay_line(self.line, u, k, self.delay, self.fraction if self.fractional else None)
        stages = None
        if self.lagged:
            target = np.minimum(np.maximum(cmd, self.lo), self.hi)
            start = target if k == 0 else self.positions
            tau = np.array([j * 0.5 / self.substeps * dt for j in range(2 * self.substeps + 1)])
            stages = actuator_stages(start, target, target, self.bandwidth, self.rate, tau)
            positions = stages[-1].copy()
        else:
            s = self.positions
            target = cmd if k == 0 else s + np.minimum(np.maximum(cmd - s, -self.rate * dt), self.rate * dt)
            positions = np.minimum(np.maximum(target, self.lo), self.hi)
        stuck = np.flatnonzero(active & (self.stuck >= 0))
        if len(stuck):
            positions[stuck, self.stuck[stuck]] = self.stuck_at[stuck]
            if stages is not None:
                stages[:, stuck, self.stuck[stuck]] = self.stuck_at[stuck]
        self.positions = np.where(self.wrapped[:, None], positions, u)
        return active, stages

    def _effective(self, v, active):
        """What the plant gets of positions ``v``: each input's effectiveness after a fault."""
        return np.where(active[:, None], v * self.effectiveness, v)

    def step(self, u, dt: float) -> np.ndarray:
        """One control period of every member (``ActuatedSystemPlant.step``; the bare plant's for one without)."""
        active, stages = self._actuate(u, dt)
        now = [r for r in np.flatnonzero(active & ~self.damaged) if self.damage[r] is not None]
        if now:
            self.inner.damage_rows(now, [self.damage[r][0] for r in now], [self.damage[r][1] for r in now])
            self.damaged[now] = True
        if stages is None:
            return self.inner.step(self._effective(self.positions, active), dt)
        h = dt / self.substeps
        for j in range(self.substeps):
            mean = (stages[2 * j] + 4.0 * stages[2 * j + 1] + stages[2 * j + 2]) / 6.0
            x = self.inner.step(self._effective(mean, active), h)
        return x

    def last_command(self, u, dt: float) -> None:
        """The command stamped at the end of the run: the actuators take it (no step follows)."""
        before = self.positions
        self._actuate(u, dt)
        self.positions = np.where(self.wrapped[:, None], self.positions, before)


class SensorRows:
    """N members' sensors (``sensors.ClassSensors``; None: the truth), ``measure`` of every member at once."""

    def __init__(self, sensors, n: int, n_eta: int, n_input: int) -> None:
        sensors = list(sensors)
        C = 2 * n + n_eta + n_input
        self.models = sensors
        self.sigma = np.stack([s._sigma if s is not None else np.zeros(C) for s in sensors])
        self.bias = np.stack([s._bias if s is not None else np.zeros(C) for s in sensors])
        self.latency = np.array([s.latency_steps if s is not None else 0 for s in sensors], dtype=int)
        self.noisy = np.array([s is not None and s.noisy for s in sensors])
        self.ideal = np.array([s is None or s.ideal for s in sensors])
        self.history = np.zeros((int(self.latency.max()) + 1, len(sensors), C))
        self.block = np.zeros((len(sensors), NOISE_BLOCK, C))     # each member's next steps of draws
        self.cut = (2 * n, 2 * n + n_eta)
        self.k = 0

    def measure(self, x, eta, applied):
        """(x, eta, applied) as the laws are given them at this step (``ClassSensors.measure`` of every member)."""
        a, b = self.cut
        seen = self.measure_rows(x, eta, applied)
        return seen[:, :a], seen[:, a:b], seen[:, b:]

    def measure_rows(self, x, eta, applied) -> np.ndarray:
        """What :meth:`measure` gives, as one (N, channels) array: [x, eta, applied] as measured.

        Written in place into the latency ring (a 1,000-member batch measures every step)."""
        k, self.k = self.k, self.k + 1
        L = len(self.history)
        m = self.history[k % L]
        a, b = self.cut
        m[:, :a], m[:, a:b], m[:, b:] = x, eta, applied
        ideal = np.flatnonzero(self.ideal)
        truth = m[ideal]                              # a member without sensors is given the truth itself
        m += self.bias
        noisy = np.flatnonzero(self.noisy)
        if len(noisy):
            if k % NOISE_BLOCK == 0:                  # each member's own stream, a block at a time
                for i in noisy:
                    self.models[i]._rng.standard_normal(out=self.block[i])
            if len(noisy) == len(m):
                m += self.sigma * self.block[:, k % NOISE_BLOCK]
            else:
                m[noisy] += self.sigma[noisy] * self.block[noisy, k % NOISE_BLOCK]
        seen = self.history[np.maximum(k - self.latency, 0) % L, np.arange(len(m))]
        seen[ideal] = truth
        return seen

    def keep_rows(self, rows) -> None:
        """Keep only members ``rows`` (a batch dropping its departed members); their draws go on unchanged."""
        self.models = [self.models[i] for i in rows]
        for name in ("sigma", "bias", "latency", "noisy", "ideal"):
            setattr(self, name, getattr(self, name)[rows])
        self.history, self.block = self.history[:, rows], self.block[rows]
