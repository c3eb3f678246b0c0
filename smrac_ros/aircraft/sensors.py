"""What the controller measures of the airplane: sensor noise, constant biases and latency.

A real airplane's controller never sees its true state. At each control step ``k`` the sensors
take the true state x_k = [phi, theta, psi, p, q, r, alpha, beta] and the surface positions
delta_k, and the controller is given

    m_k = [x_k, delta_k] + bias + sigma * w_k,        w_k ~ N(0, I) (11 values),

``sensors.latency_steps`` = L steps old: the controller at step k sees m_{k-L} (m_0 before there
is one that old). The noise is white, ``sigma`` its rms per sample per channel group (attitude,
rates, air data, surfaces); the biases are constant (the surface sensors have none). With every
key at 0 the measurement *is* the truth (the same arrays, so every record stays bit for bit).

The draws come from one generator seeded by ``sensors.seed`` alone, 11 values a step whether a
group is noisy or not, so the same member sees the same noise under every law (common random
numbers) and switching one group's noise on leaves the others' draws as they were.
:class:`BatchedSensors` is the same for many members at once, equal draw for draw.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np

from smrac_ros.systems.sensors import NOISE_BLOCK, SensorModel

N_CHANNELS = 11                   # phi, theta, psi, p, q, r, alpha, beta, aileron, rudder, elevator


@dataclass(frozen=True)
class SensorSpec:
    """The ``sensors.*`` keys in SI units (rad, rad/s)."""

    noise_attitude: float = 0.0
    noise_rates: float = 0.0
    noise_air_data: float = 0.0
    noise_surfaces: float = 0.0
    bias_attitude: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_rates: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_air_data: Tuple[float, float] = (0.0, 0.0)
    latency_steps: int = 0
    seed: int = 0

    @classmethod
    def from_scenario(cls, sc) -> "SensorSpec":
        """From a :class:`smrac_ros.scenario.Scenario` (its keys are in deg and deg/s)."""
        r = np.radians
        return cls(float(r(sc["sensors.noise_attitude_deg"])), float(r(sc["sensors.noise_rates_dps"])),
                   float(r(sc["sensors.noise_air_data_deg"])), float(r(sc["sensors.noise_surfaces_deg"])),
                   tuple(r(sc["sensors.bias_attitude_deg"]).tolist()), tuple(r(sc["sensors.bias_rates_dps"]).tolist()),
                   tuple(r(sc["sensors.bias_air_data_deg"]).tolist()), int(sc["sensors.latency_steps"]),
                   int(sc["sensors.seed"]))

    @property
    def sigma(self) -> np.ndarray:
        """Noise rms per channel (11,)."""
        return np.array([self.noise_attitude] * 3 + [self.noise_rates] * 3 + [self.noise_air_data] * 2
                        + [self.noise_surfaces] * 3)

    @property
    def bias(self) -> np.ndarray:
        """Constant bias per channel (11,)."""
        return np.array(list(self.bias_attitude) + list(self.bias_rates) + list(self.bias_air_data) + [0.0] * 3)

    @property
    def noisy(self) -> bool:
        return bool(np.any(self.sigma > 0.0))

    @property
    def ideal(self) -> bool:
        """The measurement is the truth: no noise, no bias, no latency."""
        return not self.noisy and not np.any(self.bias != 0.0) and self.latency_steps == 0


class Sensors(SensorModel):
    """The sensors of one airplane (the class's, ``smrac_ros.systems.sensors``, on its 11 channels): call
    :meth:`measure` once per control step, in order.

    Parameters
    ----------
    spec : SensorSpec
    """

    def __init__(self, spec: SensorSpec) -> None:
        super().__init__(spec.sigma, spec.bias, spec.latency_steps, spec.seed)
        self.spec = spec

    def measure(self, x, surfaces) -> Tuple[np.ndarray, np.ndarray]:
        """(measured state (8,), measured surface positions (3,)) of this step's truth.

        With :attr:`SensorSpec.ideal` the inputs are returned as they are.
        """
        if self.ideal:
            return x, surfaces
        seen = self.measure_vector(np.concatenate([x, surfaces]))
        return seen[:8].copy(), seen[8:].copy()


class BatchedSensors:
    """:class:`Sensors` of many members at once; member i draws exactly what ``Sensors`` draws for it.

    Parameters
    ----------
    specs : sequence of SensorSpec
        One per member; their latencies may differ.
    """

    def __init__(self, specs: Sequence[SensorSpec]) -> None:
        self.n = len(specs)
        self.ideal = all(s.ideal for s in specs)
        self._sigma = np.array([s.sigma for s in specs])
        self._bias = np.array([s.bias for s in specs])
        self._noisy = np.array([s.noisy for s in specs])
        self._latency = np.array([s.latency_steps for s in specs], dtype=int)
        self._rngs = [np.random.default_rng(s.seed) if s.noisy else None for s in specs]
        self._noisy_rows = np.flatnonzero(self._noisy)
        self._blocks = np.zeros((self.n, NOISE_BLOCK, N_CHANNELS))    # each member's next NOISE_BLOCK steps of draws
        self._used = NOISE_BLOCK                      # rows of the block already consumed
        self._ring = np.zeros((int(self._latency.max(initial=0)) + 1, self.n, N_CHANNELS))
        self._rows = np.arange(self.n)
        self._k = 0

    def measure(self, x: np.ndarray, surfaces: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(measured states (n, 8), measured surfaces (n, 3)) of this step's truths."""
        if self.ideal:
            return x, surfaces
        if self._used == NOISE_BLOCK:
            for i in self._noisy_rows:                 # each member's own stream, drawn in place
                self._rngs[i].standard_normal(out=self._blocks[i])
            self._used = 0
        size = self._ring.shape[0]
        m = self._ring[self._k % size]
        m[:, :8], m[:, 8:] = x, surfaces
        m += self._bias
        if self._noisy_rows.size == self.n:
            m += self._sigma * self._blocks[:, self._used]
        elif self._noisy_rows.size:
            rows = self._noisy_rows
            m[rows] += self._sigma[rows] * self._blocks[rows, self._used]
        self._used += 1
        # step k sees step max(k - L, 0)
        seen = self._ring[np.maximum(self._k - self._latency, 0) % size, self._rows]
        self._k += 1
        return seen[:, :8], seen[:, 8:]          # views of a fresh array (the gather copies)

    def keep_rows(self, rows: np.ndarray) -> None:
        """Keep only members ``rows`` (a batch dropping its departed members); draws go on unchanged."""
        self.n = len(rows)
        self._sigma, self._bias = self._sigma[rows], self._bias[rows]
        self._noisy, self._latency = self._noisy[rows], self._latency[rows]
        self._rngs = [self._rngs[i] for i in rows]
        self._noisy_rows = np.flatnonzero(self._noisy)
        self._blocks = self._blocks[rows]
        self._ring = np.ascontiguousarray(self._ring[:, rows])
        self._rows = np.arange(self.n)
