"""What the law measures of any system: white noise and constant biases per labelled group, and latency.

At each control step k the sensors take the truth's m_k = [sigma_k, omega_k, eta_k, applied_k] (the
actuators' positions last) and the law is given

    m_k + bias + noise * w_k,        w_k ~ N(0, I), one value per channel,

``latency_steps`` = L steps old: the law at step k sees m_{k-L} (m_0 before there is one that old).
The draws come from one generator seeded by ``sensors.seed`` alone, every channel each step whether
it is noisy or not, so the same member sees the same noise under every law (common random numbers)
and switching one group's noise on leaves the others' draws as they were. With no noise, bias or
latency the measurement *is* the truth (the same arrays, so a record stays bit for bit).
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

NOISE_BLOCK = 256                 # steps of noise drawn at once (the stream does not depend on it)


class ClassSensors:
    """The sensors of a system over the class's groups: ``measure(x, eta, applied)`` as the loop calls it.

    Noise, bias and latency over one measured vector [x, eta, applied]; call :meth:`measure` (or
    :meth:`measure_vector`) once a step, in order.

    Parameters
    ----------
    n, n_eta, n_input : int
        Sizes of sigma (and omega), eta and the input.
    noise, bias : dict
        Per group (``sigma``, ``omega``, ``eta``, ``input``): n numbers each (a group left out: 0),
        the rms of the white noise per sample and the constant bias.
    latency_steps, seed : int
    """

    GROUPS = ("sigma", "omega", "eta", "input")

    def __init__(self, n: int, n_eta: int, n_input: int, noise: dict, bias: dict, latency_steps: int,
                 seed: int) -> None:
        self._sizes = dict(sigma=n, omega=n, eta=n_eta, input=n_input)
        vector = lambda group: np.concatenate([np.broadcast_to(np.asarray(group.get(g, 0.0), float),   # noqa: E731
                                                               (self._sizes[g],)) for g in self.GROUPS])
        # per channel; batch_hardware.SensorRows reads _sigma, _bias, latency_steps, noisy, ideal and _rng
        self._sigma, self._bias = vector(noise), vector(bias)
        self.latency_steps = int(latency_steps)
        self.noisy = bool(np.any(self._sigma > 0.0))
        self.ideal = not self.noisy and not np.any(self._bias != 0.0) and self.latency_steps == 0
        self._rng = np.random.default_rng(seed)
        self._block = np.zeros((0, len(self._sigma)))
        self._history: list = []          # the last latency_steps + 1 measurements, oldest first
        self._cut = (2 * n, 2 * n + n_eta)

    def _noise(self) -> np.ndarray:
        if not len(self._block):
            self._block = self._rng.standard_normal((NOISE_BLOCK, len(self._sigma)))
        w, self._block = self._block[0], self._block[1:]
        return w

    def measure_vector(self, m) -> np.ndarray:
        """What the law is given of this step's truth ``m`` (N,) (a new array; ``m`` itself when ideal)."""
        if self.ideal:
            return m
        m = m + self._bias
        if self.noisy:
            m = m + self._sigma * self._noise()
        self._history.append(m)
        if len(self._history) > self.latency_steps + 1:
            self._history.pop(0)
        return self._history[0]

    def measure(self, x, eta, applied) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, eta, applied) as the law is given them at this step."""
        if self.ideal:
            return x, eta, applied
        seen = self.measure_vector(np.concatenate([x, eta, applied]))
        a, b = self._cut
        return seen[:a].copy(), seen[a:b].copy(), seen[b:].copy()
