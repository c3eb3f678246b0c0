"""The airplane's members batched: many perturbed airplanes stepped together in the class's batch engine.

The definition of a run stays ``run_sampled``; the class's engine (``smrac_ros.systems.batch.run_batch``)
is its twin over a leading member axis, and member i of ``run_batched(scenarios)`` equals
``run_sampled(scenarios[i])`` in every recorded quantity (a test holds random members with every
option to 1e-9; a member flying a saturated limit cycle amplifies round-off exponentially and parts
from run_sampled at that level). What this module gives that engine for the airplane:
:class:`AircraftPlants`, the structured airframes' RK4 through their actuators (delay, lag, rate and
position limits, faults; the RK4 a compiled loop over the members, ``plant_kernel``), and
:class:`AircraftMetrics`, what a campaign keeps of a member (``keep="metrics"``), accumulated step by
step. A JSBSim plant or the extra pitch terms' airframe cannot be stacked: those members' plants step
one by one while their laws step together (a campaign's first line says so).
"""

from __future__ import annotations

from typing import Dict, List, Sequence

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.report import PHASES
from smrac_ros.aircraft.build import build
from smrac_ros.aircraft.batch_kernel import accumulate_step, accumulate_surfaces
from smrac_ros.aircraft.plant import AircraftPlant
from smrac_ros.systems.actuator_kernel import actuator_stages, push_delay_line
from smrac_ros.systems import batch
from smrac_ros.aircraft.plant_kernel import coefficient_rows, rk4_period
from smrac_ros.aircraft import adapters as airframe
from smrac_ros.systems import RunRecord, run_sampled, system_of
from smrac_ros.systems.loop import TRACE_PERIOD_S, trace_stride  # noqa: F401  (the traces' period)


def inner_law(sc: Scenario) -> str:
    """The inner law a batch steps: smrac (also dynamic_inversion: SMRAC with adaptation off) or one of the
    class's (``class_laws.CLASS_LAWS``)."""
    return "smrac" if sc["controller.law"] == "dynamic_inversion" else sc["controller.law"]


def run_batched(scenarios: Sequence[Scenario], keep: str = "records") -> list:
    """One result per scenario, its members batched in the class's engine (``systems.batch.run_batch``).

    Parameters
    ----------
    scenarios : sequence of Scenario
    keep : {"records", "metrics"}
        "records": a ``RunRecord`` per member, as ``run_sampled`` gives it. "metrics": only what
        ``report.metrics`` takes from a record (per-phase peak, RMS and final of every error,
        saturation and dead-zone time, min sigma_min(B_hat)) plus the largest ``|A_hat|``, ``|B_hat|``
        (Frobenius), accumulated step by step (:class:`AircraftMetrics`), and ``attitude_trace_deg``:
        ``|phi, theta, psi error|`` every ``TRACE_PERIOD_S`` (NaN after a departure), for a campaign's
        envelope. Memory per member is that trace, whatever else the run holds (campaigns).
    """
    if keep not in ("records", "metrics"):
        raise ValueError(f"keep: must be 'records' or 'metrics', got {keep!r}")
    out: list = [None] * len(scenarios)
    groups: Dict[tuple, List[int]] = {}
    for i, sc in enumerate(scenarios):
        # a batch shares the period, the length, the departure, the law and its regressor (the pitch terms),
        # and the plant's kind and substeps
        groups.setdefault((sc.dt_ns, sc.steps, sc["scenario.departure_deg"], inner_law(sc), sc["controller.pitch_terms"],
                           sc["plant.backend"], sc["scenario.plant_substeps"]), []).append(i)
    cache = _process_cache()
    for members in groups.values():
        for i, res in zip(members, _batch([scenarios[i] for i in members], keep, cache)):
            out[i] = res
    return out


def _batch(scenarios, keep: str, cache) -> list:
    """Members that share a batch (``run_batched``'s groups) through the class's engine; one by one through
    ``run_sampled`` when their laws cannot be stacked (``batch.batchable``)."""
    system = system_of(scenarios[0])
    objects = [airframe.run_objects(sc, objects=build(sc, cache)) for sc in scenarios]
    if batch.batchable(system, objects) is not None:
        return [sampled_member(sc, keep) for sc in scenarios]
    return batch.run_batch(system, scenarios, objects, metrics=AircraftMetrics if keep == "metrics" else None)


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


class AircraftMetrics:
    """Per-member metrics accumulated step by step (the fields of ``record_metrics``): the class's batch
    engine's ``metrics`` for the airplane (``systems.batch.run_batch``).

    Parameters
    ----------
    scenarios : sequence of Scenario
    objects : sequence of RunObjects
        The members' objects (``adapters.run_objects``: the airplane's own behind them).
    dt : float
        The control period [s].
    steps : int
    """

    def __init__(self, scenarios, objects, dt: float, steps: int) -> None:
        n = len(scenarios)
        sc = list(scenarios)
        own = [o.own for o in objects]
        roll_in = np.array([s["maneuver.roll_in_start"] for s in sc])
        roll_out = np.array([o.maneuver.roll_out_start for o in own])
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
        self.stride = trace_stride(dt)
        self.trace = np.full((n, steps // self.stride + 1, 3), np.nan)
        self.dt = dt
        rate = np.stack([o.truth.surface_rate for o in own])
        self.rate_limit = np.where(rate > 0, 0.99 * rate, np.inf)
        self.rate_sumsq = np.zeros((n, 3))
        self.rate_count = np.zeros(n, dtype=int)
        self.on_limit = np.zeros((n, 3), dtype=int)
        self.fault_time = np.array([s["faults.time_s"] for s in sc]) - 1e-12
        self.after_peak = np.full(n, np.nan)
        self.last_time = np.array([s["scenario.duration"] for s in sc]) - LAST_S - 1e-12
        self.last_peak = np.full(n, np.nan)
        self.B_true = np.stack([ac.b_matrix(o.truth) for o in own])
        self.B_err = np.zeros((n, 2))
        self.n = n

    def add_applied(self, alive, k, before, after) -> None:
        """The surfaces' motion over step k (k >= 1; the record's np.diff of its surface positions)."""
        if k == 0:
            return
        accumulate_surfaces(alive, before, after, self.dt, self.rate_limit, self.rate_sumsq, self.rate_count,
                            self.on_limit)

    def add(self, alive, k, t, x, eta, ref, A_hat, B_hat, diag) -> None:
        """Step k of every alive member (``batch_kernel.accumulate_step``): the class's states ``x`` (N, 6) and
        air data ``eta`` (N, 2), the estimates before this step's update."""
        accumulate_step(alive, k, t, np.concatenate([x, eta], 1), ref, A_hat, B_hat, diag, self.phase_ends, self.stride, self.trace,
                        self.peak, self.sumsq, self.final, self.count, self.sat, self.dead_zone, self.sigma_min,
                        self.A_norm, self.fault_time, self.after_peak, self.last_time, self.last_peak,
                        self.B_true, self.B_err, self.B_norm)

    def keep_rows(self, rows) -> None:
        """Keep members ``rows`` only (a batch dropping its departed members)."""
        _keep_rows(self, rows, self.n)

    def result(self, i: int, meta: dict) -> dict:
        """Member (row) ``i``'s result, its record's ``meta`` given (the status, a departure's time)."""
        dt = self.dt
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


_MEMBER_AXIS_1 = ("coef", "coef_damaged")        # (K, N, ...) arrays: members on the second axis


def _keep_rows(obj, rows: np.ndarray, n: int) -> None:
    """Keep members ``rows`` (of ``n``) in every per-member attribute of ``obj``.

    Per-member attributes are arrays whose first axis has the members (or, for
    ``_MEMBER_AXIS_1``, the second), lists of one entry a member, and dicts of such arrays;
    ``obj.n`` follows. Only for batches that are never as few members as a constant array's first axis
    (the engine compacts batches of at least ``systems.batch.COMPACT_MIN_MEMBERS``).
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


class AircraftPlants:
    """N structured airframes (``AircraftPlant``) stepped together: each member's actuators (delay, lag, rate
    and position limits, ``actuators.gain``) and in-flight faults, then RK4 of the 8-state model through the
    actuators' positions at the RK4 stages (``plant_kernel.rk4_period``, a compiled loop over the members).
    The class's batch engine's plant for the airplane (``System.stack_plants``: :meth:`of`).

    Parameters
    ----------
    plants : sequence of AircraftPlant
    """

    def __init__(self, plants) -> None:
        plants = list(plants)
        self.n, self.substeps = len(plants), plants[0].substeps
        truth = [p.params for p in plants]

        def col(values):
            return np.array(values, dtype=float)
        self.truth = {k: col([P[k] for P in truth]) for k in ac.DERIVATIVES}
        self.t_alpha0 = col([P.alpha0 for P in truth])
        self.t_gV = col([P.g_over_V for P in truth])
        self.t_c0 = np.cos(col([P.theta0 for P in truth]))
        self.t_sa0, self.t_ca0 = np.sin(self.t_alpha0), np.cos(self.t_alpha0)
        self.coef = coefficient_rows(self.truth)
        self.x = np.stack([p.x for p in plants])
        self.x0 = self.x.copy()
        self.d = np.stack([p.d for p in plants])
        self.lo = np.stack([P.surface_min for P in truth])
        self.hi = np.stack([P.surface_max for P in truth])
        self.rate = np.stack([P.surface_rate for P in truth])
        self.bw = col([p.actuator.bandwidth for p in plants])
        self.delay = np.array([p.actuator.delay_steps for p in plants], dtype=int)
        self.fraction = np.array([p.actuator.delay_fraction for p in plants])      # the fractional delay
        self.fractional = bool((self.fraction > 0).any())
        self.gain = np.stack([np.ones(3) if p.gain is None else np.asarray(p.gain, float) for p in plants])
        self.any_gain = bool((self.gain != 1.0).any())
        self.any_lag = bool((self.bw > 0).any())
        self.line = np.zeros((self.n, max(1, self.delay.max()) + 1 + self.fractional, 3))
        self.surfaces = np.zeros((self.n, 3))
        self.alive = np.ones(self.n, dtype=bool)
        self.k = 0                                   # periods actuated so far
        self._init_faults(plants)

    @classmethod
    def of(cls, plants):
        """The airplanes' plants (the loop's ``adapters.AirframePlant``) as one, or None unless every one is
        the structured airframe without the extra pitch terms, with the same substeps."""
        inner = [getattr(p, "inner", None) for p in plants]
        if (not all(type(p) is AircraftPlant and not p.params.pitch_terms for p in inner)
                or len({p.substeps for p in inner}) > 1):
            return None
        return cls(inner)

    def _init_faults(self, plants) -> None:
        """In-flight faults (``FaultSpec``) as arrays: the step, effectiveness, a stuck surface, the damaged coefficients."""
        faults = [p.fault for p in plants]
        self.any_fault = any(f is not None for f in faults)
        if not self.any_fault:
            return
        never = np.iinfo(np.int64).max
        self.fault_step = np.array([f.step if f is not None else never for f in faults])
        self.fault_eff = np.stack([np.array(f.effectiveness if f is not None else (1.0, 1.0, 1.0)) for f in faults])
        self.fault_stuck = np.array([f.stuck if f is not None and f.stuck is not None else -1 for f in faults])
        self.stuck_at = np.zeros(self.n)
        damaged = [f.damaged if f is not None and f.damaged is not None else p.params for f, p in zip(faults, plants)]
        self.any_damage = any(f is not None and f.damaged is not None for f in faults)
        if self.any_damage:
            self.truth_damaged = {k: np.array([P[k] for P in damaged], dtype=float) for k in ac.DERIVATIVES}
            self.coef_damaged = coefficient_rows(self.truth_damaged)
            self.has_damage = np.array([f is not None and f.damaged is not None for f in faults])

    # -- what the engine reads --------------------------------------------------------------
    @property
    def eta(self) -> np.ndarray:
        return self.x[:, airframe.FIRST_ETA:].copy()

    @property
    def applied(self) -> np.ndarray:
        """The surface positions [rad] (aileron, rudder, elevator) of every member."""
        return self.surfaces

    def reset_rows(self, rows) -> None:
        """Departed members: back at their start, not integrated again (harmless finite rows)."""
        self.x[rows] = self.x0[rows]
        self.alive[rows] = False

    def keep_rows(self, rows) -> None:
        """Keep members ``rows`` only (a batch dropping its departed members)."""
        _keep_rows(self, rows, self.n)

    # -- one period -------------------------------------------------------------------------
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

    def _actuator_stages(self, u, k):
        """``ActuatedPlant.actuate`` for every member: the positions (stages, N, 3) at the RK4 stage times of
        period k for commands ``u``, from the positions at t_k; the delay line is updated in place."""
        dt, surfaces = self.dt, self.surfaces
        # delay line: the command that acts now is the one of step k - D (the first one before that)
        cmd = push_delay_line(self.line, u, k, self.delay, self.fraction if self.fractional else None)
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

    def _actuate_and_step(self, u, dt: float, integrate: bool):
        """``AircraftPlant.step`` (``actuate`` alone unless ``integrate``) for every member."""
        k, self.k, self.dt = self.k, self.k + 1, dt
        h = dt / self.substeps
        stages = self._actuator_stages(u * self.gain if self.any_gain else u, k)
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

    def step(self, u, dt: float) -> np.ndarray:
        """One control period of every member with command ``u`` (N, 3); the class's states (N, 6)."""
        self._actuate_and_step(u, dt, integrate=True)
        return self.x[:, :airframe.FIRST_ETA].copy()

    def last_command(self, u, dt: float) -> None:
        """The command stamped at the end of the run: the actuators take it (no step follows)."""
        self._actuate_and_step(u, dt, integrate=False)
