"""Batched sampled-data simulator: many perturbed airplanes stepped together as arrays.

The definition of a run stays ``run_sampled``; this is its twin for the Monte Carlo campaigns: member
i of ``run_batched(scenarios)`` equals ``run_sampled(scenarios[i])`` in every recorded quantity
(a test holds random members with every option to 1e-9; a member flying a saturated limit cycle
amplifies round-off exponentially and parts from run_sampled at that level). Per step, for all
members at once:
the reference sample (one sequence per distinct reference, shared), the alpha/beta loop's reference
rates, the members' own law stacked over the member axis (the core's SMRAC, ``core.law.SmracLaw``, or
one of the class's laws, ``systems.class_laws``: the very implementation ``run_sampled`` flies as a
batch of one), and the plant's RK4 through its actuators (delay, lag, rate and position limits; the
RK4 itself is a compiled loop over the members, ``plant_kernel``). A member that loses control
(``sampled.departed``) is frozen there with status "diverged" and never touches the others.

Members run batched when they share the control period, the run length and the RK4 substeps; a
member with the extra pitch terms or a JSBSim plant runs through ``run_sampled`` itself
(``run_batched`` says which in ``meta["engine"]``).
"""

from __future__ import annotations

import math
from typing import Dict, List, Sequence

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.report import PHASES
from smrac_ros.aircraft.build import build
from smrac_ros.aircraft.batch_kernel import accumulate_step, accumulate_surfaces
from smrac_ros.systems.actuator_kernel import actuator_stages, push_delay_line
from smrac_ros.systems.batch import StepRecorder, reference_rows
from smrac_ros.systems.batch_hardware import SensorRows
from smrac_ros.aircraft.plant_kernel import coefficient_rows, rk4_period
from smrac_ros.aircraft import adapters as airframe
from smrac_ros.core.law import SmracLaw, sigma_min_rows
from smrac_ros.systems import class_laws
from smrac_ros.systems import RunRecord, run_sampled, system_of
from smrac_ros.systems.loop import TRACE_PERIOD_S, trace_stride  # noqa: F401  (the traces' period)

# the per-step arrays of the batch's own recorder (8-state rows; ``airframe.record`` makes the class's record)
STEP_FIELDS = ("t", "x", "ref", "u", "surfaces", "A_hat", "B_hat", "diagnostics", "measured")

def vectorised(sc: Scenario) -> bool:
    """True when every option of ``sc`` has a batched form here (JSBSim's plant and the extra pitch terms
    run member by member)."""
    return sc["plant.backend"] == "structured" and sc["controller.pitch_terms"] == "none"


def inner_law(sc: Scenario) -> str:
    """The inner law a batch steps: smrac (also dynamic_inversion: SMRAC with adaptation off) or one of the
    class's (``class_laws.CLASS_LAWS``)."""
    return "smrac" if sc["controller.law"] == "dynamic_inversion" else sc["controller.law"]


def run_batched(scenarios: Sequence[Scenario], keep: str = "records") -> list:
    """One result per scenario, batched where possible.

    Parameters
    ----------
    scenarios : sequence of Scenario
    keep : {"records", "metrics"}
        "records": a ``RunRecord`` per member, as ``run_sampled`` gives it. "metrics": only what
        ``report.metrics`` takes from a record (per-phase peak, RMS and final of every error,
        saturation and dead-zone time, min sigma_min(B_hat)) plus the largest ``|A_hat|``, ``|B_hat|``
        (Frobenius), accumulated step by step, and ``attitude_trace_deg``: ``|phi, theta, psi
        error|`` every ``TRACE_PERIOD_S`` (NaN after a departure), for a campaign's envelope. Memory
        per member is that trace, whatever else the run holds (campaigns).
    """
    if keep not in ("records", "metrics"):
        raise ValueError(f"keep: must be 'records' or 'metrics', got {keep!r}")
    out: list = [None] * len(scenarios)
    groups: Dict[tuple, List[int]] = {}
    alone: Dict[tuple, List[int]] = {}
    for i, sc in enumerate(scenarios):
        if vectorised(sc):
            groups.setdefault((sc.dt_ns, sc.steps, sc["scenario.plant_substeps"], inner_law(sc)), []).append(i)
        else:
            # a batch shares the period, the length, the departure, the law and its regressor (the pitch terms)
            alone.setdefault((sc.dt_ns, sc.steps, sc["scenario.departure_deg"], sc["controller.law"],
                              sc["controller.pitch_terms"]), []).append(i)
    cache = _process_cache()
    for members in alone.values():
        for i, res in zip(members, _plants_alone([scenarios[i] for i in members], keep, cache)):
            out[i] = res
    for members in groups.values():
        for i, res in zip(members, _Batch([scenarios[i] for i in members], cache).run(keep)):
            out[i] = res
    return out


# References and gains of the distinct settings seen, kept across calls: a campaign worker runs chunk
# after chunk of members that share them (build.build's cache; their samples are the class's,
# ``systems.batch.reference_rows``). A JSBSim member's reference is its own (designed on its own draw of
# the identified model): a comparison's 200 members and its sweep's members hold about 1,400 of them.
_CACHE: Dict[tuple, object] = {}
_CACHE_LIMIT = 2048


def _process_cache() -> Dict[tuple, object]:
    """The process's cache, its oldest entries dropped first once it holds more than ``_CACHE_LIMIT``."""
    while len(_CACHE) > _CACHE_LIMIT:
        del _CACHE[next(iter(_CACHE))]
    return _CACHE


def _plants_alone(scenarios, keep: str, cache) -> list:
    """Members whose plants this batch cannot step (JSBSim's instances, the extra pitch terms' airframe): their
    laws stacked in the class's batch engine (``smrac_ros.systems.batch``), each plant stepped on its own."""
    from smrac_ros.systems import batch, system_of
    system = system_of(scenarios[0])
    built = [build(sc, cache) for sc in scenarios]
    objects = [airframe.run_objects(sc, objects=o) for sc, o in zip(scenarios, built)]
    if batch.batchable(system, objects) is not None:
        return [sampled_member(sc, keep) for sc in scenarios]
    records = batch.run_batch(system, scenarios, objects)
    if keep == "records":
        return records
    return [record_metrics(rec, o.maneuver.roll_out_start, sc) for rec, o, sc in zip(records, built, scenarios)]


LAST_S = 2.0             # the "final" error: the largest over the last 2 s of the run


def sampled_member(sc: Scenario, keep: str = "records"):
    """One member through ``run_sampled`` itself (built once): its record, or its metrics result.

    The reference and the gains come from the process's cache, shared with the batch: a JSBSim
    member of a comparison flies about 40 times per law on one reference, which would otherwise
    be a third of each run's cost.
    """
    o = build(sc, _process_cache())
    rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
    rec.meta["engine"] = "run_sampled"
    return rec if keep == "records" else record_metrics(rec, o.maneuver.roll_out_start, sc)


def record_metrics(rec: RunRecord, roll_out_start: float, sc: Scenario) -> dict:
    """The "metrics" result of one record (what the batch accumulates), from ``report.metrics``."""
    from smrac_ros.aircraft.report import errors_deg, metrics, phases
    m = metrics(rec, phases(rec.t, sc["maneuver.roll_in_start"], sc["maneuver.roll_duration"], roll_out_start))
    out = {"status": m["status"], "errors": m["errors"], "saturation_time_s": m["saturation_time_s"],
           "sigma_min_B_hat_min": m["estimates"]["sigma_min_B_hat_min"],
           "dead_zone_time_s": m["estimates"]["dead_zone_time_s"],
           "A_hat_norm_max": float(np.linalg.norm(rec.A_hat, axis=(1, 2)).max()),
           "B_hat_norm_max": float(np.linalg.norm(rec.B_hat, axis=(1, 2)).max())}
    stride = trace_stride(rec.meta["dt"])
    trace = np.full((sc.steps // stride + 1, 3), np.nan)
    e = np.abs(errors_deg(rec)[::stride, :3])
    trace[:len(e)] = e
    out["attitude_trace_deg"] = trace
    if "departure_time_s" in m:
        out["departure_time_s"] = m["departure_time_s"]
    out.update(effort_and_learning(rec, sc))
    return out


def effort_and_learning(rec: RunRecord, sc: Scenario) -> dict:
    """What a record says of the surfaces' work, the attitude after the faults' time, and B_hat's error.

    ``surface_rate_rms_dps`` and ``rate_limit_time_s`` per surface (the true actuator outputs; on a
    rate limit: moving at 99 % of ``actuators.rate_dps`` or more), ``after_fault_attitude_peak_deg``
    (the largest attitude error from ``faults.time_s`` on), ``last_attitude_peak_deg`` (the largest
    over the last ``LAST_S`` seconds of a run in control; NaN for one that departed) and
    ``B_hat_error_fro`` at the first
    and the last step (against the true B).
    """
    dt = rec.meta["dt"]
    rate = np.diff(rec.applied, axis=0) / dt if len(rec.applied) > 1 else np.zeros((0, 3))
    limit = np.radians(np.asarray(sc["actuators.rate_dps"], dtype=float))
    on = np.abs(rate) >= 0.99 * np.where(limit > 0, limit, np.inf)
    e = np.abs(rec.x[:, :3] - rec.ref[:, :3]).max(1) if len(rec.x) else np.zeros(0)
    after = e[rec.t >= sc["faults.time_s"] - 1e-12]
    last = e[rec.t >= sc["scenario.duration"] - LAST_S - 1e-12] if rec.meta["status"] == "ok" else np.zeros(0)
    names = ac.SURFACE_LABELS
    return {"surface_rate_rms_dps": {n: float(np.degrees(np.sqrt(np.mean(rate[:, i] ** 2)))) if len(rate) else 0.0
                                     for i, n in enumerate(names)},
            "rate_limit_time_s": {n: float(on[:, i].sum() * dt) for i, n in enumerate(names)},
            "after_fault_attitude_peak_deg": float(np.degrees(after.max())) if len(after) else float("nan"),
            "last_attitude_peak_deg": float(np.degrees(last.max())) if len(last) else float("nan"),
            "B_hat_error_fro": (float(np.linalg.norm(rec.B_hat[0] - rec.B_true)),
                                float(np.linalg.norm(rec.B_hat[-1] - rec.B_true)))}


class _Metrics:
    """Per-member metrics accumulated step by step (the fields of ``record_metrics``)."""

    def __init__(self, batch: "_Batch") -> None:
        n = batch.n
        sc = batch.scenarios
        roll_in = np.array([s["maneuver.roll_in_start"] for s in sc])
        roll_out = np.array([o.maneuver.roll_out_start for o in batch.objects])
        duration = np.array([s["maneuver.roll_duration"] for s in sc])
        # when level_in, roll_in, turn and roll_out end (level_out runs to the end)
        self.phase_ends = np.stack([roll_in, roll_in + duration, roll_out, roll_out + duration], 1)
        shape = (n, len(PHASES), 8)
        self.peak, self.sumsq, self.final = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self.count = np.zeros((n, len(PHASES)), dtype=int)
        self.sat = np.zeros((n, 3), dtype=int)
        self.dead_zone = np.zeros(n, dtype=int)
        self.sigma_min = np.full(n, np.inf)
        self.A_norm = np.zeros(n)
        self.B_norm = np.zeros(n)
        self.stride = trace_stride(batch.dt)
        self.trace = np.full((n, batch.steps // self.stride + 1, 3), np.nan)
        self.dt = batch.dt
        self.rate_limit = np.where(batch.rate > 0, 0.99 * batch.rate, np.inf)
        self.rate_sumsq = np.zeros((n, 3))
        self.rate_count = np.zeros(n, dtype=int)
        self.on_limit = np.zeros((n, 3), dtype=int)
        self.fault_time = np.array([s["faults.time_s"] for s in sc]) - 1e-12
        self.after_peak = np.full(n, np.nan)
        self.last_time = np.array([s["scenario.duration"] for s in sc]) - LAST_S - 1e-12
        self.last_peak = np.full(n, np.nan)
        self.B_true = np.stack([ac.b_matrix(o.truth) for o in batch.objects])
        self.B_err = np.zeros((n, 2))

    def add_surfaces(self, alive, k, before, after) -> None:
        """The surfaces' motion over step k (k >= 1; the record's np.diff of its surface positions)."""
        if k == 0:
            return
        accumulate_surfaces(alive, before, after, self.dt, self.rate_limit, self.rate_sumsq, self.rate_count,
                            self.on_limit)

    def add(self, alive, k, t, x, ref, A_hat, B_hat, diag) -> None:
        """Step k of every alive member (``batch_kernel.accumulate_step``)."""
        accumulate_step(alive, k, t, x, ref, A_hat, B_hat, diag, self.phase_ends, self.stride, self.trace,
                        self.peak, self.sumsq, self.final, self.count, self.sat, self.dead_zone, self.sigma_min,
                        self.A_norm, self.fault_time, self.after_peak, self.last_time, self.last_peak,
                        self.B_true, self.B_err, self.B_norm)

    def result(self, i: int, dt: float, meta: dict) -> dict:
        from smrac_ros.aircraft.report import ERROR_LABELS, ERROR_UNITS
        errors = {}
        for j, name in enumerate(PHASES):
            c = self.count[i, j]
            if c:
                errors[name] = {lab: {"peak": float(self.peak[i, j, q]), "rms": float(np.sqrt(self.sumsq[i, j, q] / c)),
                                      "final": float(self.final[i, j, q]), "unit": ERROR_UNITS[q]}
                                for q, lab in enumerate(ERROR_LABELS)}
        out = {"status": meta["status"], "errors": errors,
               "saturation_time_s": {n: float(self.sat[i, q] * dt) for q, n in enumerate(ac.SURFACE_LABELS)},
               "sigma_min_B_hat_min": float(self.sigma_min[i]), "dead_zone_time_s": float(self.dead_zone[i] * dt),
               "A_hat_norm_max": float(self.A_norm[i]), "B_hat_norm_max": float(self.B_norm[i]),
               "attitude_trace_deg": self.trace[i]}
        if "departure_time" in meta:
            out["departure_time_s"] = meta["departure_time"]
        names = ac.SURFACE_LABELS
        c = self.rate_count[i]
        out["surface_rate_rms_dps"] = {n: float(np.degrees(np.sqrt(self.rate_sumsq[i, q] / c))) if c else 0.0
                                       for q, n in enumerate(names)}
        out["rate_limit_time_s"] = {n: float(self.on_limit[i, q] * dt) for q, n in enumerate(names)}
        out["after_fault_attitude_peak_deg"] = float(self.after_peak[i])
        out["last_attitude_peak_deg"] = float(self.last_peak[i]) if meta["status"] == "ok" else float("nan")
        out["B_hat_error_fro"] = (float(self.B_err[i, 0]), float(self.B_err[i, 1]))
        return out


# A metrics batch drops its departed members once they are this share of it (and it has at least
# COMPACT_MIN_MEMBERS): a law whose members depart early (dynamic inversion on a wrong model)
# would otherwise step their frozen rows to the end, where the per-run loop stops at once.
COMPACT_DEAD_FRACTION = 0.25
COMPACT_MIN_MEMBERS = 64
_MEMBER_AXIS_1 = ("refs", "coef", "coef_damaged")        # (K, N, ...) arrays: members on the second axis


def _keep_rows(obj, rows: np.ndarray, n: int) -> None:
    """Keep members ``rows`` (of ``n``) in every per-member attribute of ``obj``.

    Per-member attributes are arrays whose first axis has the members (or, for
    ``_MEMBER_AXIS_1``, the second), lists of one entry a member, and dicts of such arrays;
    ``obj.n`` follows. Only for batches of at least ``COMPACT_MIN_MEMBERS``, where no
    constant array (3 x 10 masks and the like) has a first axis of ``n``.
    """
    for name, v in list(vars(obj).items()):
        if name in _MEMBER_AXIS_1 and isinstance(v, np.ndarray):
            setattr(obj, name, np.ascontiguousarray(v[:, rows]))
        elif isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n:
            setattr(obj, name, v[rows])
        elif isinstance(v, list) and len(v) == n:
            setattr(obj, name, [v[i] for i in rows])
        elif (isinstance(v, dict) and v and all(isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] == n
                                                for a in v.values())):
            setattr(obj, name, {key: a[rows] for key, a in v.items()})
    if getattr(obj, "n", None) == n:
        obj.n = len(rows)


class _Batch:
    """N members with a common period, length and substeps."""

    def __init__(self, scenarios: Sequence[Scenario], cache: Dict[tuple, object]) -> None:
        self.scenarios = list(scenarios)
        sc0 = self.scenarios[0]
        self.n, self.dt_ns, self.steps, self.substeps = len(self.scenarios), sc0.dt_ns, sc0.steps, sc0["scenario.plant_substeps"]
        self.dt = self.dt_ns * 1e-9
        objs = [build(sc, cache) for sc in self.scenarios]
        self.objects = objs
        self._roll_out = tuple(o.maneuver.roll_out_start for o in objs)       # by member (compaction leaves it whole)
        self.refs = reference_rows(system_of(sc0), self.scenarios, [o.maneuver for o in objs], self.dt_ns, self.steps)

        def col(values):
            return np.array(values, dtype=float)
        # truth (plant) and nominal (controller) parameters, one entry per member
        self.truth = {k: col([o.truth[k] for o in objs]) for k in ac.DERIVATIVES}
        self.t_alpha0 = col([o.truth.alpha0 for o in objs])
        self.t_gV = col([o.truth.g_over_V for o in objs])
        self.t_c0 = np.cos(col([o.truth.theta0 for o in objs]))
        self.t_sa0, self.t_ca0 = np.sin(self.t_alpha0), np.cos(self.t_alpha0)
        self.coef = coefficient_rows(self.truth)
        self.nom = {k: col([o.nominal[k] for o in objs]) for k in ("za", "yb")}     # the alpha/beta loop's
        self.n_alpha0 = col([o.nominal.alpha0 for o in objs])
        self.n_gV = col([o.nominal.g_over_V for o in objs])
        self.n_c0 = np.cos(col([o.nominal.theta0 for o in objs]))
        self.x = np.stack([o.plant.x for o in objs])
        self.x0 = self.x.copy()
        self.d = np.stack([o.plant.d for o in objs])
        # actuators
        self.lo = np.stack([o.truth.surface_min for o in objs])
        self.hi = np.stack([o.truth.surface_max for o in objs])
        self.rate = np.stack([o.truth.surface_rate for o in objs])
        self.bw = col([o.plant.actuator.bandwidth for o in objs])
        self.delay = np.array([o.plant.actuator.delay_steps for o in objs], dtype=int)
        self.fraction = np.array([o.plant.actuator.delay_fraction for o in objs])      # the fractional delay
        self.fractional = bool((self.fraction > 0).any())
        self.gain = np.stack([np.ones(3) if o.plant.gain is None else np.asarray(o.plant.gain, float) for o in objs])
        self.any_gain = bool((self.gain != 1.0).any())
        self.line = np.zeros((self.n, max(1, self.delay.max()) + 1 + self.fractional, 3))
        self.surfaces = np.zeros((self.n, 3))
        # the law: each member's own, stacked over the member axis (SMRAC's, dynamic inversion's, or one of the
        # class's laws), so the batch steps the very law run_sampled flies
        self.law = inner_law(sc0)
        ctrls = [o.controller for o in objs]
        if self.law == "smrac":
            self.control = SmracLaw.stack([c.estimates.law for c in ctrls])
        else:
            self.control = class_laws.stack(ctrls)
            self.model_inputs = np.array([c.inputs_source == "model" for c in ctrls]) if self.law in class_laws.INDI_LAWS else None
            if self.model_inputs is not None and self.model_inputs.any():
                # controller.indi_surfaces model: the law's own copy of the scenario's actuators, driven by its commands
                self.m_line, self.m_surfaces, self._k_law = np.zeros_like(self.line), np.zeros((self.n, 3)), 0
        self._init_faults(objs)
        self.A_0 = np.stack([c.estimates.A_hat for c in ctrls])
        self.B_0 = np.stack([c.estimates.B_hat for c in ctrls])
        self.ab_loop = np.array([sc["controller.alpha_beta_loop"] for sc in self.scenarios])
        self.k_alpha = col([sc["controller.k_alpha"] for sc in self.scenarios])
        self.k_beta = col([sc["controller.k_beta"] for sc in self.scenarios])
        self.limit = np.radians(col([sc["scenario.departure_deg"] for sc in self.scenarios]))
        # which options any member uses (the others' terms are skipped for the whole batch)
        self.any_ab_loop = bool(self.ab_loop.any())
        self.any_lag = bool((self.bw > 0).any())

    def _init_faults(self, objs) -> None:
        """In-flight faults (``FaultSpec``) as arrays: the step, effectiveness, a stuck surface, the damaged coefficients."""
        faults = [o.plant.fault for o in objs]
        self.any_fault = any(f is not None for f in faults)
        if not self.any_fault:
            return
        never = self.steps + 10
        self.fault_step = np.array([f.step if f is not None else never for f in faults])
        self.fault_eff = np.stack([np.array(f.effectiveness if f is not None else (1.0, 1.0, 1.0)) for f in faults])
        self.fault_stuck = np.array([f.stuck if f is not None and f.stuck is not None else -1 for f in faults])
        self.stuck_at = np.zeros(self.n)
        damaged = [f.damaged if f is not None and f.damaged is not None else o.truth for f, o in zip(faults, objs)]
        self.any_damage = any(f is not None and f.damaged is not None for f in faults)
        if self.any_damage:
            self.truth_damaged = {k: np.array([P[k] for P in damaged], dtype=float) for k in ac.DERIVATIVES}
            self.coef_damaged = coefficient_rows(self.truth_damaged)
            self.has_damage = np.array([f is not None and f.damaged is not None for f in faults])

    # -- the law ----------------------------------------------------------------------------
    def _alpha_beta_rates(self, x):
        da = x[:, 6] - self.n_alpha0
        G = self.n_gV * (np.cos(x[:, 1]) * np.cos(x[:, 0]) - self.n_c0)
        a_dot = x[:, 4] - x[:, 3] * x[:, 7] + self.nom["za"] * da + G
        b_dot = (self.nom["yb"] * x[:, 7] + x[:, 3] * (np.sin(self.n_alpha0) + da) - x[:, 5] * np.cos(self.n_alpha0)
                 + self.n_gV * np.cos(x[:, 1]) * np.sin(x[:, 0]))
        return np.stack([a_dot, b_dot], -1)

    def command(self, x, ref):
        """u (N, 3) of every member's law, with the alpha/beta loop's reference rates
        (``AircraftController.reference_rates``)."""
        sigma = x[:, 0:3]
        sigma_r, omega_r, omega_r_dot = ref[:, 0:3], ref[:, 3:6].copy(), ref[:, 6:9].copy()
        if self.any_ab_loop:
            ref_state = np.concatenate([ref[:, 0:6], ref[:, 12:14]], 1)
            e_ab = x[:, 6:8] - ref[:, 12:14]
            e_ab_dot = self._alpha_beta_rates(x) - self._alpha_beta_rates(ref_state)
            on = self.ab_loop.astype(float)
            omega_r[:, 1] -= on * self.k_alpha * e_ab[:, 0]
            omega_r[:, 2] += on * self.k_beta * e_ab[:, 1]
            omega_r_dot[:, 1] -= on * self.k_alpha * e_ab_dot[:, 0]
            omega_r_dot[:, 2] += on * self.k_beta * e_ab_dot[:, 1]
        if self.law == "smrac":
            return self.control.command(sigma, x[:, 3:6], x[:, 6:8], sigma_r, omega_r, omega_r_dot)
        # the trim surfaces: where INDI's first increment starts (the reference's u_r)
        return self.control.command_rows(sigma, x[:, 3:6], x[:, 6:8], sigma_r, omega_r, omega_r_dot, ref[:, 9:12])

    def step_estimates(self, u, applied):
        """One step of every member's law (``step_estimates`` of its per-run form): SMRAC's estimates, INDI's
        filters, the incremental SMRAC's estimator, L1's predictor."""
        if self.law == "smrac":
            self.control.step_estimates(self.dt, u, applied)
            return
        if self.model_inputs is not None and self.model_inputs.any():
            modelled = u if self._k_law == 0 else self.m_surfaces
            self.m_surfaces = self._actuator_stages(u, self._k_law, self.m_line, self.m_surfaces)[-1].copy()
            applied = np.where(self.model_inputs[:, None], modelled, applied)
            self._k_law += 1
        self.control.step_rows(u, applied)

    def diagnostics(self, V):
        """The class's diagnostics of every member (y, V, the dead-zone and projection flags, saturation,
        sigma_min(B_hat)), then the law's own."""
        c = self.control
        own = [] if self.law == "smrac" else c.own_signal_rows()
        dz = c.dead_zone_active if self.law == "smrac" else np.zeros(self.n, dtype=bool)
        y = c.last[1] if self.law == "smrac" else c.y
        return np.concatenate([y, V[:, None], dz[:, None].astype(float), c.projection_active[:, None].astype(float),
                               c.saturated.astype(float), sigma_min_rows(c.B_hat)[:, None]] + own, 1)

    # -- the plant --------------------------------------------------------------------------
    def _forcing(self, u):
        """Surface and disturbance terms (..., 3, N) of surface positions u (..., N, 3)."""
        T = self.truth
        a, r, e = u[..., 0], u[..., 1], u[..., 2]
        return np.stack([T["lda"] * a + T["ldr"] * r + self.d[:, 0], T["mde"] * e + self.d[:, 1],
                         T["nda"] * a + T["ndr"] * r + self.d[:, 2]], -2)

    def _fault_surfaces(self, stages, k):
        """A stuck surface stays where it was when its fault came (``ActuatedPlant.actuate``)."""
        stuck = self.fault_stuck >= 0
        if not stuck.any():
            return stages
        rows = np.flatnonzero(stuck & (k >= self.fault_step))
        starting = rows[self.fault_step[rows] == k]
        self.stuck_at[starting] = self.surfaces[starting, self.fault_stuck[starting]]
        stages[:, rows, self.fault_stuck[rows]] = self.stuck_at[rows]
        return stages

    def _actuator_stages(self, u, k, line, surfaces):
        """``ActuatedPlant.actuate`` for every member: the positions (stages, N, 3) at the RK4 stage
        times of period k for commands ``u``, from ``surfaces`` (the positions at t_k); ``line`` is
        the delay line, updated in place."""
        dt = self.dt
        # delay line: the command that acts now is the one of step k - D (the first one before that)
        cmd = push_delay_line(line, u, k, self.delay, self.fraction if self.fractional else None)
        first = k == 0
        # instantaneous actuators: per-step rate limit, then position limits
        if first:
            held = cmd
        else:
            held = surfaces + np.minimum(np.maximum(cmd - surfaces, -self.rate * dt), self.rate * dt)
        held = np.minimum(np.maximum(held, self.lo), self.hi)
        target = np.minimum(np.maximum(cmd, self.lo), self.hi)
        start = target if first else surfaces
        if self.any_lag:
            tau = np.arange(2 * self.substeps + 1) * (0.5 / self.substeps) * dt
            return actuator_stages(start, target, held, self.bw, self.rate, tau)
        return np.broadcast_to(held, (2 * self.substeps + 1,) + held.shape)

    def actuate_and_step(self, u, k, integrate: bool):
        """``AircraftPlant.actuate`` (+ RK4 when ``integrate``) for every member."""
        h = self.dt / self.substeps
        stages = self._actuator_stages(u * self.gain if self.any_gain else u, k, self.line, self.surfaces)
        if self.any_fault:
            stages = self._fault_surfaces(np.array(stages), k)
        self.surfaces = stages[-1].copy()
        if not integrate:
            return
        if self.any_fault:
            active = (k >= self.fault_step)[:, None]
            felt = stages * np.where(active, self.fault_eff, 1.0)[None]     # what the airframe feels
            if self.any_damage and (k == self.fault_step).any():
                now = self.has_damage & (k == self.fault_step)
                self.coef[:, now] = self.coef_damaged[:, now]
                for key in ("lda", "ldr", "mde", "nda", "ndr"):
                    self.truth[key] = np.where(now, self.truth_damaged[key], self.truth[key])
            F = np.ascontiguousarray(self._forcing(felt))
        else:
            F = np.ascontiguousarray(self._forcing(stages))     # (stages, 3, N)
        self.x = rk4_period(self.x, F, self.coef, self.t_alpha0, self.t_sa0, self.t_ca0, self.t_gV, self.t_c0,
                            h, self.substeps, self.alive)

    # -- the run ----------------------------------------------------------------------------
    def _meta(self, i: int, departure_time: float) -> dict:
        """The record meta of member ``i`` (diverged at ``departure_time`` unless that is NaN)."""
        sc = self._members[i]
        meta = {"scenario": sc["scenario.name"], "system": "aircraft", "dt": self.dt, "status": "ok", **airframe.describe(sc),
                "roll_out_start": self._roll_out[i], "engine": "batched"}
        if not math.isnan(departure_time):
            meta.update(status="diverged", departure_time=departure_time)
        return meta

    def run(self, keep: str = "records") -> list:
        n, steps = self.n, self.steps
        self._members = tuple(self.scenarios)    # a tuple: compaction leaves it whole
        acc = _Metrics(self) if keep == "metrics" else None
        self.alive = np.ones(n, dtype=bool)
        ends = np.full(n, steps + 1)
        departure = np.full(n, np.nan)
        keys = STEP_FIELDS
        rec = StepRecorder(steps) if acc is None else None
        models = [o.sensors for o in self.objects]          # the class's sensors of each member, batched
        sensors = None if all(m.ideal for m in models) else SensorRows(models, 3, 2, 3)
        index = np.arange(n)                  # the member of each row (rows drop out when compacted)
        done: Dict[int, dict] = {}             # metrics results of the members dropped so far
        for k in range(steps + 1):
            t = k * self.dt_ns * 1e-9
            x, ref = self.x.copy(), self.refs[k]
            out = ac.departed(x, ref[:, 0:3], self.limit) & self.alive
            if out.any():
                # frozen: its record ends here; the arrays go on with harmless finite values
                ends[index[out]], departure[index[out]] = k, t
                self.alive &= ~out
                self.x[out] = self.x0[out]
                if self.law == "smrac":
                    self.control.restart(np.flatnonzero(out), self.A_0[out], self.B_0[out])
                x = self.x.copy()
                if (acc is not None and self.n >= COMPACT_MIN_MEMBERS
                        and (~self.alive).sum() >= COMPACT_DEAD_FRACTION * self.n and self.alive.any()):
                    for row in np.flatnonzero(~self.alive):      # a departed member's metrics are final
                        i = int(index[row])
                        done[i] = acc.result(row, self.dt, self._meta(i, float(departure[i])))
                    rows, m = np.flatnonzero(self.alive), self.n
                    for obj in (self, acc):
                        _keep_rows(obj, rows, m)
                    if self.law == "smrac":
                        self.control.keep(rows)
                    else:
                        class_laws.keep(self.control, rows)
                    if sensors is not None:
                        sensors.keep_rows(rows)
                    index, x = index[rows], self.x.copy()
                    ref = self.refs[k]
            if not self.alive.any():
                break
            x_seen, surfaces_seen = x, self.surfaces
            if sensors is not None:
                seen = sensors.measure_rows(x[:, :airframe.FIRST_ETA], x[:, airframe.FIRST_ETA:], self.surfaces)
                x_seen, surfaces_seen = seen[:, :x.shape[1]], seen[:, x.shape[1]:]     # the 8-state rows, the surfaces
            u = self.command(x_seen, ref)
            law = self.control
            if acc is not None:
                A_before, B_before = law.A_hat.copy(), law.B_hat.copy()
            else:
                rec.put("A_hat", k, law.A_hat)
                rec.put("B_hat", k, law.B_hat)
            applied = u if k == 0 else surfaces_seen
            self.step_estimates(u, applied)
            y = law.last[1] if self.law == "smrac" else law.y
            diag = self.diagnostics(np.einsum("ni,nij,nj->n", y, law.P, y))
            if acc is not None:
                acc.add(self.alive, k, t, x, ref, A_before, B_before, diag)
            else:
                rec.put("diagnostics", k, diag)
                rec.put("t", k, np.full(n, t))
                rec.put("x", k, x)
                rec.put("ref", k, ref)
                rec.put("u", k, u)
                rec.put("measured", k, np.concatenate([x_seen, surfaces_seen], 1))
            before = self.surfaces.copy() if acc is not None else None
            self.actuate_and_step(u, k, integrate=k < steps)
            if acc is not None:
                acc.add_surfaces(self.alive, k, before, self.surfaces)
            if acc is None:
                rec.put("surfaces", k, self.surfaces)
        if acc is not None:
            done.update({int(i): acc.result(row, self.dt, self._meta(int(i), float(departure[i])))
                         for row, i in enumerate(index)})
            return [done[i] for i in range(n)]
        records = []
        for i, (sc, o) in enumerate(zip(self.scenarios, self.objects)):
            m = int(ends[i])
            meta = self._meta(i, float(departure[i]))
            arrays = {key: rec.member(key, i, m) for key in keys}
            arrays["applied"] = arrays.pop("surfaces")
            records.append(airframe.record(**arrays, A_true=ac.a_matrix(o.truth), B_true=ac.b_matrix(o.truth), meta=meta))
        return records
