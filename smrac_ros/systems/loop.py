"""The sampled-data loop every system flies in (:func:`run_system`) and the class's metrics of a run."""

from __future__ import annotations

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


def run_system(system: System, sc, objects: Optional[RunObjects] = None) -> RunRecord:
    """The sampled-data loop of every system, the definition of what the ROS stack must reproduce.

    At t_k = k dt_ns: the sensors measure the plant's x_k, eta_k and the actuators' positions; the law
    reads them and the reference sample r(t_k), commands u_k (Eq. 17) and advances its estimates by
    one Euler step with u_k and the measured positions; the plant integrates [t_k, t_k+1] with u_k
    held, through its actuators.

    A run whose error passes ``system.departure``, or whose state is not finite, stops there with
    ``meta["status"] == "diverged"`` and ``meta["departure_time"]``: its record ends at the last
    step inside the limit. A plant that cannot go on (``PlantFailure``) ends the run with status
    "failed" and the reason in ``meta["failure"]``; the record keeps every step up to it.
    """
    o = objects if objects is not None else system.build(sc)
    sensors = o.sensors if o.sensors is not None else TruthSensors
    plant, controller = o.plant, o.controller
    diagnose = getattr(controller, "diagnostics", None)
    last_command = getattr(plant, "last_command", None)
    n_steps, dt_ns = sc.steps, sc.dt_ns
    dt = dt_ns * 1e-9
    rows: Dict[str, list] = {k: [] for k in ("t", "x", "eta", "ref", "u", "applied", "A_hat", "B_hat", "error",
                                             "measured", "diagnostics")}
    meta = {"scenario": sc["scenario.name"], "system": system.name, "dt": dt, "status": "ok"}
    x = np.array(o.x0, dtype=float)
    for k in range(n_steps + 1):
        t = k * dt_ns * 1e-9
        r = o.reference.sample(t)
        rv = r.as_vector()
        err = system.error(x, rv) if np.all(np.isfinite(x)) else math.inf
        if not err <= system.departure:
            meta.update(status="diverged", departure_time=t)
            break
        eta = np.asarray(plant.eta, dtype=float)
        x_seen, eta_seen, applied_seen = sensors.measure(x, eta, np.asarray(plant.applied, dtype=float))   # at t_k
        u = np.asarray(controller.command(x_seen, eta_seen, r), dtype=float)
        est = controller.estimates
        rows["A_hat"].append(est.A_hat.copy())
        rows["B_hat"].append(est.B_hat.copy())
        controller.step_estimates(dt, u, applied_seen)
        for key, value in (("t", t), ("x", x), ("eta", eta), ("ref", rv), ("u", u), ("error", err),
                           ("measured", np.concatenate([x_seen, eta_seen, applied_seen]))):
            rows[key].append(value)
        rows["diagnostics"].append(diagnose() if diagnose is not None else ())
        failure = None
        if k < n_steps:
            try:
                x = np.asarray(plant.step(u, dt), dtype=float)
            except PlantFailure as exc:          # the run ends here; what it recorded is kept
                failure = exc.during_step(t)
                meta.update(status="failed", failure=failure, failure_time=t)
        elif last_command is not None:
            last_command(u, dt)
        rows["applied"].append(np.array(plant.applied, dtype=float))    # over [t_k, t_k+1)
        if failure:
            break
    steps = len(rows["t"])
    arrays = {k: np.array(v, dtype=float) for k, v in rows.items()}
    for key in ("eta", "diagnostics"):
        arrays[key] = arrays[key].reshape(steps, -1)
    meta.update(system.describe(sc) if system.describe is not None else {})
    meta.update(o.meta)
    return RunRecord(A_true=o.A_true, B_true=o.B_true, meta=meta, **arrays)


def departure_index(rec: RunRecord, departure: float) -> Optional[int]:
    """Index of the first step whose error passes ``departure`` or whose state is not finite, or None."""
    with np.errstate(invalid="ignore"):
        bad = ~(np.all(np.isfinite(rec.x), axis=1) & (rec.error <= departure))
    return int(np.argmax(bad)) if bad.any() else None


TRACE_PERIOD_S = 0.1        # a campaign's error traces: one sample every 0.1 s


def trace_stride(dt: float) -> int:
    """Control steps between two samples of a campaign's error trace."""
    return max(1, int(round(TRACE_PERIOD_S / dt)))


STEP_FIELDS = ("t", "x", "eta", "ref", "u", "applied", "A_hat", "B_hat", "error", "measured", "diagnostics")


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
