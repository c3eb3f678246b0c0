"""The work of one campaign task: a chunk of members, run together, reduced to table columns.

These functions run on Dask workers (or in the calling process): they take the campaign as plain
data (``CampaignSpec.payload``) and member indices, and return columns plus the chunk's part of
the attitude-error envelope. A member's row depends on (spec, index) alone, never on the chunk
it ran in (a test holds chunkings bit for bit).
"""

from __future__ import annotations

import math
import os
import socket
import time
from typing import Dict, List, Sequence

import numpy as np

from smrac_ros.campaign.metrics import metric_names, passes, system_row
from smrac_ros.campaign.spec import CampaignSpec
from smrac_ros.scenario import Scenario
from smrac_ros.systems import batch, run_system, system_of
from smrac_ros.systems.loop import trace_stride

ENGINES = ("batched", "sampled")
# the envelope: per trace sample and axis, a histogram of |attitude error| over log-spaced bins
# (0, 1e-3 deg, ..., 180 deg; 2.3 % wide), summable over chunks, so percentile bands over time
# need no member's history.
ENVELOPE_EDGES = np.concatenate([[0.0], np.geomspace(1e-3, 180.0, 520)])


# members the class's batch engine steps at once: each keeps its whole record until its row is made
BATCH_MEMBERS = 250


def member_results(scenarios: Sequence[Scenario], engine: str = "batched") -> List[dict]:
    """Each member's {"row", "status", "trace"}: its system's own batch (``System.run_members``), the class's
    batch engine (``smrac_ros.systems.batch``, members with the same period, length and departure together),
    or, with ``engine`` "sampled" or members that cannot step together, one member at a time in the loop;
    its row from ``System.record_metrics`` and its trace the error."""
    system = system_of(scenarios[0])
    if system.run_members is not None:
        return system.run_members(scenarios, engine)
    out: List[dict] = [None] * len(scenarios)
    built: Dict[int, object] = {}
    if engine == "batched":
        groups: Dict[tuple, List[int]] = {}
        for i, sc in enumerate(scenarios):
            m = system_of(sc)
            groups.setdefault((sc.dt_ns, sc.steps, m.departure, m.eta_labels), []).append(i)
        for members in groups.values():
            for start in range(0, len(members), BATCH_MEMBERS):
                part = members[start:start + BATCH_MEMBERS]
                member = system_of(scenarios[part[0]])
                objects = [member.build(scenarios[i]) for i in part]
                built.update(zip(part, objects))
                if batch.batchable(member, objects) is None:
                    for i, rec in zip(part, batch.run_batch(member, [scenarios[i] for i in part], objects)):
                        out[i] = _result(system_of(scenarios[i]), rec, scenarios[i])
    for i, sc in enumerate(scenarios):
        if out[i] is None:
            member = system_of(sc)
            out[i] = _result(member, run_system(member, sc, built.get(i)), sc)
    return out


def _result(system, rec, sc) -> dict:
    return {"row": system_row(system, rec), "status": rec.meta["status"],
            "trace": rec.error[::trace_stride(sc.dt_ns * 1e-9)][:, None]}


def how_members_run(scenario: Scenario, engine: str = "batched") -> str:
    """How a campaign of ``scenario``'s members runs: "batched" (the plants one by one where they cannot be
    stacked: the law still steps once for all), or "one member at a time (why)"."""
    if engine == "sampled":
        return "one member at a time (--engine sampled)"
    system = system_of(scenario)
    if system.run_members is not None and system.batches is not None and system.batches(scenario):
        return "batched"                        # the system's own engine (the aircraft's on its structured plant)
    objects = [system.build(scenario)]
    why = batch.batchable(system, objects)
    if why is not None:
        return f"one member at a time ({why})"
    if batch.plants_alone(system, objects):
        plant = getattr(objects[0].plant, "inner", objects[0].plant)        # behind the system's adapter, if any
        return f"batched, the plants one by one (system {system.name}'s {type(plant).__name__} has no batch form)"
    return "batched"


def envelope_counts(traces: np.ndarray) -> np.ndarray:
    """(T, axes, bins) counts of the traces (members, T, axes); NaN samples (after a departure) are not
    counted. The aircraft's axes are phi, theta, psi; another system's trace is its one error."""
    n_bins = len(ENVELOPE_EDGES) - 1
    m, T, axes = traces.shape
    idx = np.clip(np.searchsorted(ENVELOPE_EDGES, traces, side="right") - 1, 0, n_bins - 1)
    valid = np.isfinite(traces)
    flat = (np.arange(T)[None, :, None] * axes + np.arange(axes)[None, None, :]) * n_bins + idx
    counts = np.bincount(flat[valid].ravel(), minlength=T * axes * n_bins)
    return counts.reshape(T, axes, n_bins)


def run_members(payload: dict, indices: Sequence[int], engine: str = "batched") -> dict:
    """Run members ``indices`` of the campaign; their table columns and envelope counts.

    Returns
    -------
    dict
        ``columns``: {"member", draws..., "status", "passed", metrics...} (lists, one entry a member);
        ``envelope``: (T, 3, bins) int counts; ``dt``; ``elapsed_s``, ``worker`` (host:pid).
    """
    t0 = time.perf_counter()
    spec = CampaignSpec.from_payload(payload)
    indices = [int(i) for i in indices]
    scenarios = spec.member_scenarios(indices)
    results = member_results(scenarios, engine)
    rows = [r["row"] for r in results]
    cols: Dict[str, list] = {"member": indices}
    cols.update(spec.draw_columns(scenarios))
    cols["status"] = [r["status"] for r in results]
    cols["passed"] = [passes(row, spec.criteria) for row in rows]
    for name in metric_names(spec.base()):
        cols[name] = [row[name] for row in rows]
    T = spec.base().steps // trace_stride(spec.base().dt_ns * 1e-9) + 1
    axes = results[0]["trace"].shape[1] if results else 1
    traces = np.full((len(results), T, axes), np.nan)       # a dispersed duration: cut or padded to the base's
    for row, r in zip(traces, results):
        tr = r["trace"][:T]
        row[:len(tr)] = tr
    return {"columns": cols, "envelope": envelope_counts(traces), "dt": scenarios[0].dt_ns * 1e-9,
            "elapsed_s": time.perf_counter() - t0, "worker": f"{socket.gethostname()}:{os.getpid()}"}


MARGIN_KEYS = {"tdm": "actuators.delay_steps", "tlm": "sensors.latency_steps"}


def time_delay_margins(payload: dict, indices: Sequence[int], ok0: Sequence[bool], pass0: Sequence[bool],
                       engine: str = "batched", prefix: str = "tdm") -> dict:
    """The time-delay margins of members ``indices``, by bisection with all of them in one batch.

    ``prefix`` "tdm": the input delay, ``actuators.delay_steps`` (in front of the actuator: a law that
    reads the position sensors sees it there); "tlm": the sensor latency, ``sensors.latency_steps``
    (no law sees it). The columns are named ``{prefix}_bounded_s`` and so on.

    For every member, the largest extra delay steps (on top of its own) with which
    it stays in control over the whole run ("bounded"), and the largest with which it still
    passes the criteria, searched in 0 .. ``tdm_max_extra_steps``. ``ok0`` / ``pass0``: whether
    it is in control / passes with no extra delay (from the campaign run); a member that is not
    has no margin (-1 steps, NaN s). Bisection assumes a member that fails at a delay fails at
    every longer one. A margin equal to the search limit is censored (at least that much). Both
    searches start at the same midpoint and share every run they both ask for (``runs`` counts them).
    """
    t0 = time.perf_counter()
    spec = CampaignSpec.from_payload(payload)
    indices = [int(i) for i in indices]
    base = spec.member_scenarios(indices)
    top = spec.tdm_max_extra_steps
    n = len(indices)
    lo = {"bounded": np.where(ok0, 0, -1), "pass": np.where(pass0, 0, -1)}
    hi = {k: np.full(n, top + 1) for k in lo}
    iterations = runs = 0
    key = MARGIN_KEYS[prefix]
    seen: Dict[tuple, tuple] = {}        # (member, extra steps) -> (in control, passes): one run answers both searches
    while True:
        jobs = [(kind, j, (lo[kind][j] + hi[kind][j]) // 2) for kind in lo for j in range(n)
                if lo[kind][j] >= 0 and hi[kind][j] - lo[kind][j] > 1]
        if not jobs:
            break
        iterations += 1
        todo = sorted({(j, int(mid)) for _, j, mid in jobs if (j, int(mid)) not in seen})
        scenarios = [Scenario.from_flat(base[j].values, {key: base[j][key] + mid}) for j, mid in todo]
        for jm, r in zip(todo, member_results(scenarios, engine)):
            seen[jm] = (r["status"] == "ok", passes(r["row"], spec.criteria))
        runs += len(todo)
        for kind, j, mid in jobs:
            ok, passed = seen[(j, int(mid))]
            if (ok if kind == "bounded" else passed):
                lo[kind][j] = mid
            else:
                hi[kind][j] = mid
    dt = base[0].dt_ns * 1e-9
    cols: Dict[str, list] = {"member": indices}
    for kind in ("bounded", "pass"):
        steps = lo[kind]
        cols[f"{prefix}_{kind}_steps"] = [int(s) for s in steps]
        cols[f"{prefix}_{kind}_s"] = [float(s) * dt if s >= 0 else math.nan for s in steps]
        cols[f"{prefix}_{kind}_censored"] = [bool(s == top) for s in steps]
    return {"columns": cols, "iterations": iterations, "runs": runs, "elapsed_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
