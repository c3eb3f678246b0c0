"""Sampled-data simulator: the definition of what the ROS stack must reproduce.

At t_k = k * dt_ns: the controller reads what the sensors measure of the plant state x_k and of
the surface positions (``aircraft.sensors``: noise, bias, latency; the truth itself by default) and
the reference sample r(t_k), computes u_k (Eq. 17), advances its estimates by one Euler step with
u_k, and the plant integrates [t_k, t_k+1] with u_k through its actuators (delay, lag, rate and
position limits).

A run that loses control (an attitude error beyond ``scenario.departure_deg``, or a non-finite
state) stops there with ``meta["status"] == "diverged"``: its record ends at the last step inside
the limit, and every metric is taken on that part (``departure_index``). A plant that cannot go on
(``PlantFailure``: JSBSim stopped, the airframe on the ground) ends the run with ``meta["status"]
== "failed"`` and the reason in ``meta["failure"]``; the record keeps every step up to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Dict, List

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.plant import PlantFailure
from smrac_ros.sim.build import RunObjects, build
from smrac_ros.scenario import Scenario


# the per-step arrays of a RunRecord
STEP_FIELDS = ("t", "x", "ref", "u", "surfaces", "A_hat", "B_hat", "diagnostics", "measured")


@dataclass
class RunRecord:
    """Per-step arrays of a run (index k is time t_k)."""

    t: np.ndarray
    x: np.ndarray            # (N, 8) the plant's true state (every metric is taken on it)
    ref: np.ndarray          # (N, 14) reference sample vector (ReferenceSample.as_vector)
    u: np.ndarray            # (N, 3) surface command
    surfaces: np.ndarray     # (N, 3) applied surface positions over [t_k, t_k+1)
    A_hat: np.ndarray        # (N, 3, 10), or (N, 3, 10+k) with k extra pitch terms
    B_hat: np.ndarray        # (N, 3, 3)
    diagnostics: np.ndarray  # (N, 10)
    measured: np.ndarray     # (N, 11) what the controller was given: state (8) and surface positions (3)
    A_true: np.ndarray
    B_true: np.ndarray
    meta: Dict[str, object] = field(default_factory=dict)


def departed(x, sigma_r, limit_rad: float):
    """Loss of control: the state is non-finite or an attitude error exceeds ``limit_rad``.

    ``x`` (..., 8) and ``sigma_r`` (..., 3): one step, or a record's steps at once.
    """
    with np.errstate(invalid="ignore"):
        inside = np.all(np.isfinite(x), axis=-1) & (np.max(np.abs(x[..., 0:3] - sigma_r), axis=-1) <= limit_rad)
    return ~inside


def departure_index(rec: "RunRecord", limit_deg: float):
    """Index of the first step that is out of control (see :func:`departed`), or None."""
    bad = departed(rec.x, rec.ref[:, 0:3], np.radians(limit_deg))
    return int(np.argmax(bad)) if bad.any() else None


def within_control(rec: "RunRecord") -> "RunRecord":
    """The part of a record before its departure, with ``meta`` status and departure time.

    A record of ``run_sampled`` already ends there; one read back from a recording (the ROS
    stack runs to the end) is cut at the same step, so both give the same metrics.
    """
    limit = rec.meta.get("departure_deg")
    cut = departure_index(rec, limit) if limit is not None else None
    if cut is None:
        return rec
    arrays = {k: getattr(rec, k)[:cut] for k in STEP_FIELDS}
    meta = dict(rec.meta, status="diverged", departure_time=float(rec.t[cut]))
    return replace(rec, **arrays, meta=meta)


def run_sampled(sc: Scenario, objects: RunObjects = None) -> RunRecord:
    """Run the scenario at its control rate; returns the per-step record (steps + 1 samples).

    A run that departs (:func:`departed`) ends there: ``meta["status"]`` is "diverged",
    ``meta["departure_time"]`` the time of the first step out of control, and the record holds
    the steps before it. Otherwise the status is "ok".

    Any other system of the class (``system.name`` not aircraft, or ``system.module``) runs in its
    loop, ``smrac_ros.systems.run_system``, and gives its ``SystemRecord``.
    """
    from smrac_ros.systems import is_generic, run_system, system_of
    if is_generic(sc):
        return run_system(system_of(sc), sc, objects)
    o = objects or build(sc)
    dt_ns = sc.dt_ns
    dt = dt_ns * 1e-9
    n = sc.steps
    limit = np.radians(sc["scenario.departure_deg"])
    meta = {"scenario": sc["scenario.name"], "dt": dt, "status": "ok", "departure_deg": sc["scenario.departure_deg"]}
    rec: Dict[str, List] = {k: [] for k in STEP_FIELDS}
    for k in range(n + 1):
        t = k * dt_ns * 1e-9
        x = o.plant.x
        ref = o.maneuver.sample(t)
        if departed(x, ref.sigma_r, limit):
            meta.update(status="diverged", departure_time=t)
            break
        x_seen, surfaces_seen = o.sensors.measure(x, o.plant.surfaces)     # both at t_k
        u = o.controller.command(x_seen, ref)
        rec["A_hat"].append(o.controller.estimates.A_hat)
        rec["B_hat"].append(o.controller.estimates.B_hat)
        o.controller.step_estimates(dt, u, surfaces_seen)
        rec["measured"].append(np.concatenate([x_seen, surfaces_seen]))
        rec["diagnostics"].append(o.controller.diagnostics())
        rec["t"].append(t)
        rec["x"].append(x)
        rec["ref"].append(ref.as_vector())
        rec["u"].append(u)
        failure = None
        if k < n:
            try:
                o.plant.step(u, dt)
            except PlantFailure as exc:          # the run ends here; what it recorded is kept
                failure = exc.during_step(t)
                meta.update(status="failed", failure=failure, failure_time=t)
        else:
            o.plant.actuate(u, dt)
        rec["surfaces"].append(o.plant.surfaces.copy())
        if failure:
            break
    arrays = {k: np.array(v) for k, v in rec.items()}
    return RunRecord(**arrays, A_true=ac.a_matrix(o.truth), B_true=ac.b_matrix(o.truth), meta=meta)
