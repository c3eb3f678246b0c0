"""The sampled-data loop every system flies in (:func:`run_system`) and the class's metrics of a run."""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from typing import Dict, Optional

import numpy as np

from smrac_ros.systems.system import PlantFailure, RunObjects, RunRecord, System, metrics  # noqa: F401 (metrics: the class's)


class TruthSensors:
    """The law is given the truth itself (a system without a sensor model)."""

    @staticmethod
    def measure(x, eta, applied):
        return x, eta, applied


ROW_KEYS = ("t", "x", "eta", "ref", "u", "applied", "A_hat", "B_hat", "error", "measured", "diagnostics")


class SampledLoop:
    """The sampled-data loop every system flies in, one control step at a time (:func:`run_system` runs it
    to the end).

    At t_k = k dt_ns: the sensors measure the plant's x_k, eta_k and the actuators' positions; the law
    reads them and the reference sample r(t_k), commands u_k (Eq. 17) and advances its estimates by
    one Euler step with u_k and the measured positions; the plant integrates [t_k, t_k+1] with u_k
    held, through its actuators.

    A run whose error passes ``system.departure``, or whose state is not finite, stops there with
    ``meta["status"] == "diverged"`` and ``meta["departure_time"]``: its record ends at the last
    step inside the limit. A plant that cannot go on (``PlantFailure``) ends the run with status
    "failed" and the reason in ``meta["failure"]``; the record keeps every step up to it.

    ``input_offset`` (None, or one value an input) is added to the next step's command where the plant
    takes it, in front of its actuators, for that step only: the frozen loop's analysis injects its
    pulses there (``smrac_ros.campaign.frozen_loop``). :meth:`fork` gives an independent copy of the
    loop as it is now, with a record of its own that starts empty.
    """

    def __init__(self, system: System, sc, objects: Optional[RunObjects] = None) -> None:
        self.system, self.sc = system, sc
        self.objects = o = objects if objects is not None else system.build(sc)
        self._sensors = o.sensors if o.sensors is not None else TruthSensors
        self._diagnose = getattr(o.controller, "diagnostics", None)
        self._last_command = getattr(o.plant, "last_command", None)
        self.n_steps, self.dt_ns = sc.steps, sc.dt_ns
        self.rows: Dict[str, list] = {k: [] for k in ROW_KEYS}
        self.meta = {"scenario": sc["scenario.name"], "system": system.name, "dt": sc.dt_ns * 1e-9, "status": "ok"}
        self.x = np.array(o.x0, dtype=float)
        self.k = 0                   # the next control step
        self.running = True
        self.input_offset = None

    def step(self) -> bool:
        """Fly control step k (its measurement, command and the plant's period); False once the run has
        ended (the last step, a departure or a plant failure)."""
        if not self.running:
            return False
        o, rows, k, x = self.objects, self.rows, self.k, self.x
        plant, controller, system = o.plant, o.controller, self.system
        dt_ns, n_steps = self.dt_ns, self.n_steps
        dt = dt_ns * 1e-9
        t = k * dt_ns * 1e-9
        r = o.reference.sample(t)
        rv = r.as_vector()
        err = system.error(x, rv) if np.all(np.isfinite(x)) else math.inf
        if not err <= system.departure:
            self.meta.update(status="diverged", departure_time=t)
            self.running = False
            return False
        eta = np.asarray(plant.eta, dtype=float)
        x_seen, eta_seen, applied_seen = self._sensors.measure(x, eta, np.asarray(plant.applied, dtype=float))   # at t_k
        u = np.asarray(controller.command(x_seen, eta_seen, r), dtype=float)
        est = controller.estimates
        rows["A_hat"].append(est.A_hat.copy())
        rows["B_hat"].append(est.B_hat.copy())
        controller.step_estimates(dt, u, applied_seen)
        for key, value in (("t", t), ("x", x), ("eta", eta), ("ref", rv), ("u", u), ("error", err),
                           ("measured", np.concatenate([x_seen, eta_seen, applied_seen]))):
            rows[key].append(value)
        rows["diagnostics"].append(self._diagnose() if self._diagnose is not None else ())
        failure = None
        if k < n_steps:
            u_plant = u if self.input_offset is None else u + self.input_offset
            self.input_offset = None
            try:
                self.x = np.asarray(plant.step(u_plant, dt), dtype=float)
            except PlantFailure as exc:          # the run ends here; what it recorded is kept
                failure = exc.during_step(t)
                self.meta.update(status="failed", failure=failure, failure_time=t)
        elif self._last_command is not None:
            self._last_command(u, dt)
        rows["applied"].append(np.array(plant.applied, dtype=float))    # over [t_k, t_k+1)
        self.k = k + 1
        self.running = not failure and k < n_steps
        return self.running

    def fork(self) -> "SampledLoop":
        """An independent copy of the loop as it is now (plant, actuators, sensors' draws, the law's
        states), whose record starts empty."""
        rows, self.rows = self.rows, {k: [] for k in ROW_KEYS}
        try:
            return copy.deepcopy(self)
        finally:
            self.rows = rows

    def record(self) -> RunRecord:
        """The record of the steps flown so far."""
        rows, o, sc = self.rows, self.objects, self.sc
        steps = len(rows["t"])
        arrays = {k: np.array(v, dtype=float) for k, v in rows.items()}
        for key in ("eta", "diagnostics"):
            arrays[key] = arrays[key].reshape(steps, -1)
        meta = dict(self.meta)
        meta.update(self.system.describe(sc) if self.system.describe is not None else {})
        meta.update(o.meta)
        return RunRecord(A_true=o.A_true, B_true=o.B_true, meta=meta, **arrays)


def run_system(system: System, sc, objects: Optional[RunObjects] = None) -> RunRecord:
    """The sampled-data loop of every system (:class:`SampledLoop`) flown to its end: the definition of what
    the ROS stack must reproduce."""
    loop = SampledLoop(system, sc, objects)
    while loop.step():
        pass
    return loop.record()


def departure_index(rec: RunRecord, departure: float) -> Optional[int]:
    """Index of the first step whose error passes ``departure`` or whose state is not finite, or None."""
    with np.errstate(invalid="ignore"):
        bad = ~(np.all(np.isfinite(rec.x), axis=1) & (rec.error <= departure))
    return int(np.argmax(bad)) if bad.any() else None


TRACE_PERIOD_S = 0.1        # a campaign's error traces: one sample every 0.1 s


def trace_stride(dt: float) -> int:
    """Control steps between two samples of a campaign's error trace."""
    return max(1, int(round(TRACE_PERIOD_S / dt)))


STEP_FIELDS = ROW_KEYS


def within_control(rec: RunRecord, departure: float) -> RunRecord:
    """The part of a record before its departure (:func:`departure_index`), with ``meta`` status and
    departure time.

    A record of :func:`run_system` already ends there; one read back from a recording (the ROS stack
    runs to the end) is cut at the same step, so both give the same metrics.
    """
    cut = departure_index(rec, departure)
    if cut is None:
        return rec
    arrays = {k: getattr(rec, k)[:cut] for k in STEP_FIELDS}
    meta = dict(rec.meta, status="diverged", departure_time=float(rec.t[cut]))
    return replace(rec, **arrays, meta=meta)
