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
    counted. A system's own engine (``System.run_members``) may trace several axes (e.g. one per attitude
    angle); else the trace is its one error."""
    n_bins = len(ENVELOPE_EDGES) - 1
    m, T, axes = traces.shape
    idx = np.clip(np.searchsorted(ENVELOPE_EDGES, traces, side="right") - 1, 0, n_bins - 1)
    valid = np.isfinite(traces)
    flat = (np.arange(T)[None, :, None] * axes + np.arange(axes)[None, None, :]) * n_bins + idx
    counts = np.bincount(flat[valid].ravel(), minlength=T * axes * n_bins)
    return counts.reshape(T, axes, n_bins)


def _start(payload: dict, indices: Sequence[int]) -> tuple:
    """A task's start: its clock (``elapsed_s``), the campaign, the member indices as ints and their scenarios."""
    t0 = time.perf_counter()
    spec = CampaignSpec.from_payload(payload)
    indices = [int(i) for i in indices]
    return t0, spec, indices, spec.member_scenarios(indices)


def run_members(payload: dict, indices: Sequence[int], engine: str = "batched") -> dict:
    """Run members ``indices`` of the campaign; their table columns and envelope counts.

    Returns
    -------
    dict
        ``columns``: {"member", draws..., "status", "passed", metrics...} (lists, one entry a member);
        ``envelope``: (T, 3, bins) int counts; ``dt``; ``elapsed_s``, ``worker`` (host:pid).
    """
    t0, spec, indices, scenarios = _start(payload, indices)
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
# the gain margins' grid at the actuators' input: 0 to GAIN_TOP x GAIN_STEP_DB dB, up and down
GAIN_STEP_DB, GAIN_TOP = 0.5, 40
SEARCH_KINDS = ("bounded", "pass")


def _bisect(spec: CampaignSpec, base: Sequence[Scenario], ok0, pass0, searches, top: int, perturbed, engine: str):
    """Every member's largest grid index in 0 .. ``top`` with which it stays in control over the whole run
    ("bounded") and with which it still passes the criteria ("pass"), for each of ``searches``, all members
    and searches of a round in one batch.

    ``perturbed(scenario, search, i)`` is the member at grid index i of a search (0: as it is). ``ok0`` /
    ``pass0``: whether it is in control / passes at index 0 (from the campaign run); a member that is not
    has no margin (-1). Bisection assumes a member that fails at an index fails at every larger one; an
    index equal to ``top`` is censored (at least that much). A search's two kinds start at the same
    midpoint and share every run they both ask for. Returns ({(search, kind): indices}, iterations, runs).
    """
    n = len(base)
    lo = {(s, kind): np.where(ok0 if kind == "bounded" else pass0, 0, -1) for s in searches for kind in SEARCH_KINDS}
    hi = {key: np.full(n, top + 1) for key in lo}
    iterations = runs = 0
    seen: Dict[tuple, tuple] = {}        # (member, search, index) -> (in control, passes): one run answers both
    while True:
        jobs = [(key, j, (lo[key][j] + hi[key][j]) // 2) for key in lo for j in range(n)
                if lo[key][j] >= 0 and hi[key][j] - lo[key][j] > 1]
        if not jobs:
            break
        iterations += 1
        todo = sorted({(j, key[0], int(mid)) for key, j, mid in jobs if (j, key[0], int(mid)) not in seen},
                      key=lambda t: (t[0], str(t[1]), t[2]))
        for t, r in zip(todo, member_results([perturbed(base[j], srch, mid) for j, srch, mid in todo], engine)):
            seen[t] = (r["status"] == "ok", passes(r["row"], spec.criteria))
        runs += len(todo)
        for key, j, mid in jobs:
            ok, passed = seen[(j, key[0], int(mid))]
            if (ok if key[1] == "bounded" else passed):
                lo[key][j] = mid
            else:
                hi[key][j] = mid
    return lo, iterations, runs


def time_delay_margins(payload: dict, indices: Sequence[int], ok0: Sequence[bool], pass0: Sequence[bool],
                       engine: str = "batched", prefix: str = "tdm") -> dict:
    """The time-delay margins of members ``indices``, by bisection with all of them in one batch.

    ``prefix`` "tdm": the input delay, ``actuators.delay_steps`` (in front of the actuator: a law that
    reads the position sensors sees it there); "tlm": the sensor latency, ``sensors.latency_steps``
    (no law sees it). The columns are named ``{prefix}_bounded_s`` and so on: for every member the
    largest extra delay steps (on top of its own), in 0 .. ``tdm_max_extra_steps``, with which it stays
    in control over the whole run ("bounded") and with which it still passes the criteria
    (:func:`_bisect`). With ``campaign.tdm_resolution_s`` (the input delay only) the grid is that fine to the
    same limit: the delay's whole steps and its fraction ``actuators.delay_fraction``; ``_steps`` is then the
    margin's whole steps and ``_s`` the margin.
    """
    t0, spec, indices, base = _start(payload, indices)
    top, key = spec.tdm_max_extra_steps, MARGIN_KEYS[prefix]
    dt = base[0].dt_ns * 1e-9
    resolution = spec.tdm_resolution_s if prefix == "tdm" and spec.tdm_resolution_s > 0 else dt
    if resolution == dt:           # whole control steps
        lo, iterations, runs = _bisect(spec, base, ok0, pass0, [key], top,
                                       lambda sc, k, i: Scenario.from_flat(sc.values, {k: sc[k] + i}), engine)
    else:                          # a grid of ``resolution``: whole steps and their fraction
        top = int(round(top * dt / resolution))
        lo, iterations, runs = _bisect(spec, base, ok0, pass0, [key], top,
                                       lambda sc, k, i: _delayed(sc, i * resolution / dt), engine)
    cols: Dict[str, list] = {"member": indices}
    for kind in SEARCH_KINDS:
        steps = lo[(key, kind)]
        # the extra delay in whole control steps (rounded down on a finer grid) and in seconds
        cols[f"{prefix}_{kind}_steps"] = [int(s * resolution / dt + 1e-9) if s >= 0 else int(s) for s in steps]
        cols[f"{prefix}_{kind}_s"] = [float(s) * resolution if s >= 0 else math.nan for s in steps]
        cols[f"{prefix}_{kind}_censored"] = [bool(s == top) for s in steps]
    return {"columns": cols, "iterations": iterations, "runs": runs, "elapsed_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _delayed(sc: Scenario, extra_steps: float) -> Scenario:
    """``sc`` with ``extra_steps`` (a fraction allowed) more transport delay at the actuators' input."""
    total = sc["actuators.delay_steps"] + sc["actuators.delay_fraction"] + extra_steps
    whole = int(math.floor(total + 1e-9))
    fraction = total - whole
    return Scenario.from_flat(sc.values, {"actuators.delay_steps": whole,
                                          "actuators.delay_fraction": fraction if fraction > 1e-9 else 0.0})


def gain_searches(labels: Sequence[str]) -> List[tuple]:
    """The gain margins flown: (direction, channel) for each input label and for all of them at once."""
    return [(d, c) for c in list(labels) + ["all"] for d in ("up", "down")]


def _gained(sc: Scenario, search: tuple, i: int) -> Scenario:
    """``sc`` with the loop's gain at its actuators' input moved by i grid steps, up or down, on one input
    channel or on all."""
    direction, channel = search
    k = 10.0 ** ((i if direction == "up" else -i) * GAIN_STEP_DB / 20.0)
    labels = system_of(sc).input_labels
    gain = [g * k if channel in ("all", label) else g for g, label in zip(sc["actuators.gain"], labels)]
    return Scenario.from_flat(sc.values, {"actuators.gain": gain})


def gain_margins(payload: dict, indices: Sequence[int], ok0: Sequence[bool], pass0: Sequence[bool],
                 engine: str = "batched", prefix: str = "gm") -> dict:
    """The gain margins at the actuators' input of members ``indices``: the loop's gain (``actuators.gain``)
    scaled up and down on each input channel alone and on all at once, in ``GAIN_STEP_DB`` steps up to
    ``GAIN_TOP`` of them, bisected like the delay margins (:func:`_bisect`, every search of the chunk in
    one batch). Columns ``gm_{up|down}_{channel|all}_{bounded|pass}_db`` (NaN: not in control at 1) and
    ``..._censored`` (at least the grid's end)."""
    t0, spec, indices, base = _start(payload, indices)
    searches = gain_searches(system_of(base[0]).input_labels)
    lo, iterations, runs = _bisect(spec, base, ok0, pass0, searches, GAIN_TOP, _gained, engine)
    cols: Dict[str, list] = {"member": indices}
    for search in searches:
        for kind in SEARCH_KINDS:
            steps = lo[(search, kind)]
            name = f"{prefix}_{search[0]}_{search[1]}_{kind}"
            cols[f"{name}_db"] = [float(s) * GAIN_STEP_DB if s >= 0 else math.nan for s in steps]
            cols[f"{name}_censored"] = [bool(s == GAIN_TOP) for s in steps]
    return {"columns": cols, "iterations": iterations, "runs": runs, "elapsed_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def frequency_margins(payload: dict, indices: Sequence[int], ok0: Sequence[bool], pass0: Sequence[bool],
                      engine: str = "batched", prefix: str = "fm") -> dict:
    """The frozen loop's frequency-domain margins at the actuators' input of members ``indices``
    (``smrac_ros.campaign.frozen_loop``), each member's run frozen at ``campaign.frozen_instants_s`` (default:
    four instants evenly inside it), one member at a time.

    Columns ``fm_frozen`` (at least one instant linearised), ``fm_instants`` (how many were),
    ``fm_<margin>`` for every margin of :func:`frozen_loop.margins`, the worst over the instants (the
    smallest margin; the largest ``tail`` and ``fit``), and ``fm_<margin>_at_s`` (the instant it came
    from); NaN for a member not in control or with no instant linearised. ``ok0``, ``pass0`` and ``engine``
    as the other margins take them (a member not in control has none)."""
    from smrac_ros.campaign import frozen_loop
    t0, spec, indices, base = _start(payload, indices)
    at = spec.frozen_at()
    names = frozen_loop.margin_names(system_of(spec.base()).input_labels)
    cols: Dict[str, list] = {"member": indices, f"{prefix}_frozen": [], f"{prefix}_instants": []}
    for name in names:
        cols[f"{prefix}_{name}"], cols[f"{prefix}_{name}_at_s"] = [], []
    for sc, ok in zip(base, ok0):
        found = [r for r in frozen_loop.frozen_margins(system_of(sc), sc, at) if r is not None] if ok else []
        cols[f"{prefix}_frozen"].append(bool(found))
        cols[f"{prefix}_instants"].append(len(found))
        for name in names:
            worst = max if name in frozen_loop.LARGER_IS_WORSE else min
            r = worst(found, key=lambda r: r[name]) if found else None
            cols[f"{prefix}_{name}"].append(float(r[name]) if r else math.nan)
            cols[f"{prefix}_{name}_at_s"].append(float(r["t"]) if r else math.nan)
    return {"columns": cols, "iterations": 1, "runs": len(indices), "elapsed_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
