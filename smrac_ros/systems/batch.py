"""Many members of any system stepped together: the sampled-data loop of :func:`~smrac_ros.systems.loop.run_system`
over a leading member axis.

Member i of :func:`run_batch` equals ``run_system(system, scenarios[i])`` in every recorded quantity (tests
hold them to 1e-9). Per step, for all members at once: the reference samples (one sequence per distinct
reference, ``System.reference_key``), the errors and departures, the law (the members' own law stacked
over the member axis: the core's SMRAC, ``core.law.SmracLaw``, or one of the class's laws, the very
implementation the loop flies as a batch of one) and the plant's step (``System.stack_plants``: the
system's vectorised plant; a plant that cannot be stacked steps member by member while the law steps
once for all of them). A member that leaves control (``System.departure``, or a non-finite state) is
frozen there: its record ends, the others go on. A campaign keeps only what a system's metrics accumulate
step by step (``run_batch(..., metrics=...)``), and drops its departed members' rows
as they add up.

Members run together when they share the control period and the run length (:func:`batchable` says why
not otherwise); the campaign's first line says how its members run.
"""

from __future__ import annotations

import math
from typing import Dict, Optional, Sequence

import numpy as np

from smrac_ros.systems.batch_hardware import ActuatedPlants, SensorRows, actuated, lag_mix
from smrac_ros.systems.class_parts import ClassPlants
from smrac_ros.systems.sensors import ClassSensors
from smrac_ros.systems.system import PlantFailure, RunRecord, System

_REFERENCES: Dict[tuple, np.ndarray] = {}     # a process's reference samples by (system, key, dt_ns, steps), oldest first
# at most this much of them, the oldest dropped first: a comparison of members that each design their own reference
# flies each member's about 40 times per law, and every law's on the same members
_REFERENCES_BYTES = 512 * 2 ** 20


def batchable(system: System, objects) -> Optional[str]:
    """None when the members' objects (``RunObjects``) can step together; else why not, in a few words."""
    plants = [o.plant for o in objects]
    if lag_mix(plants):
        return "some members' actuators lag and some do not"
    bare = [p.plant if actuated(p) else p for p in plants]
    if any(actuated(p) for p in plants) and any(p.fault is not None and p.fault.delta_A is not None
                                                for p in plants if actuated(p)) and not hasattr(
            stack_plants(system, bare), "damage_rows"):
        return f"system {system.name}'s stacked plant takes no damage"
    c = objects[0].controller
    if not hasattr(c, "stack_rows"):
        return f"its law ({type(c).__name__}) has no batch form"
    if any(o.sensors is not None and not isinstance(o.sensors, ClassSensors) for o in objects) and not hasattr(
            type(objects[0].sensors), "stack_rows"):
        return f"system {system.name}'s own sensors have no batch form"
    if any(type(o.controller) is not type(c) for o in objects):
        return "its members fly different laws"
    shapes = {(np.shape(o.controller.estimates.A_hat), np.shape(o.controller.estimates.B_hat)) for o in objects}
    if len(shapes) > 1:
        return "its members' models have different shapes"
    return None


def stack_plants(system: System, plants):
    """The members' bare plants as one: the system's own batch form (``System.stack_plants``), else the class's
    for plants of the class (``class_parts.ClassPlants``); None when these plants cannot be stacked."""
    stacked = system.stack_plants(plants) if system.stack_plants is not None else ClassPlants.of(plants)
    return stacked if stacked is not None else OneByOne(plants)


class OneByOne:
    """Plants that cannot be stacked (an external simulator's instances, a plug-in's own) as one: each steps on its own, while the
    law steps once for all of them. A plant that cannot go on (``PlantFailure``) ends its member there
    (``failures``), as in the loop."""

    def __init__(self, plants) -> None:
        self.plants = list(plants)
        self.failures: Dict[int, str] = {}
        self._frozen: set = set()

    @property
    def eta(self) -> np.ndarray:
        return np.stack([np.asarray(p.eta, dtype=float) for p in self.plants])

    @property
    def applied(self) -> np.ndarray:
        return np.stack([np.asarray(p.applied, dtype=float) for p in self.plants])

    def reset_rows(self, rows) -> None:
        """A departed member's plant is not stepped again (its rows stay as they were)."""
        self._frozen |= {int(r) for r in rows}

    def step(self, u, dt: float) -> np.ndarray:
        out = []
        for i, p in enumerate(self.plants):
            if i in self._frozen or i in self.failures:
                out.append(self._last[i])
                continue
            try:
                out.append(np.asarray(p.step(u[i], dt), dtype=float))
            except PlantFailure as exc:
                self.failures[i] = str(exc)
                out.append(self._last[i])
        self._last = np.stack(out)
        return self._last.copy()

    def start(self, X) -> None:
        self._last = np.array(X, dtype=float)

    def last_command(self, u, dt: float) -> None:
        for i, p in enumerate(self.plants):
            if hasattr(p, "last_command"):
                p.last_command(u[i], dt)


def reference_rows(system: System, scenarios, references, dt_ns: int, steps: int) -> np.ndarray:
    """(steps + 1, N, r): every member's reference vector at every step (``references``: each member's
    ``sample(t)``), sampled once per distinct reference (``System.reference_key``) in the process."""
    rows = []
    for sc, reference in zip(scenarios, references):
        key = None if system.reference_key is None else (system.name, system.reference_key(sc), dt_ns, steps)
        if key is None or key not in _REFERENCES:
            samples = np.array([reference.sample(k * dt_ns * 1e-9).as_vector() for k in range(steps + 1)])
            if key is None:
                rows.append(samples)
                continue
            _REFERENCES[key] = samples
            while len(_REFERENCES) > 1 and sum(a.nbytes for a in _REFERENCES.values()) > _REFERENCES_BYTES:
                del _REFERENCES[next(iter(_REFERENCES))]
        rows.append(_REFERENCES[key])
    return np.stack(rows, 1)


def plants_alone(system: System, objects) -> bool:
    """True when these members' plants cannot be stacked and step one by one (:class:`OneByOne`)."""
    plants = [o.plant for o in objects]
    return isinstance(stack_plants(system, [p.plant if actuated(p) else p for p in plants]), OneByOne)


def errors(system: System, X, R) -> np.ndarray:
    """Every member's error (``System.errors`` when it has one, else ``System.error`` member by member)."""
    if system.errors is not None:
        return system.errors(X, R)
    return np.array([system.error(x, r) for x, r in zip(X, R)])


class StepRecorder:
    """The records of a batch, one (steps + 1, N, ...) array a field written a step at a time.

    Writing a step is one contiguous copy; member i's record is the view ``arrays[key][:end, i]``.
    (Per-step lists stacked on the member axis at the end held every field twice and transposed
    1.6 GB at 1,000 members: a quarter of the run. A member-major buffer written step by step
    cost more still: every write a stride apart.)
    """

    def __init__(self, steps: int) -> None:
        self.steps, self.arrays = steps, {}

    def put(self, key: str, k: int, value: np.ndarray) -> None:
        """Step k of field ``key`` for every member (copied)."""
        a = self.arrays.get(key)
        if a is None:
            a = self.arrays[key] = np.zeros((self.steps + 1,) + value.shape, dtype=float)
        a[k] = value

    def member(self, key: str, i: int, end: int) -> np.ndarray:
        """Member i's first ``end`` steps of ``key`` (a view; empty for a field never written)."""
        a = self.arrays.get(key)
        return np.zeros(0) if a is None else a[:end, i]


# A metrics batch drops its departed members once they are this share of it (and it has at least
# COMPACT_MIN_MEMBERS), when its plant, law and sensors can (``keep_rows``): a law whose members depart
# early (dynamic inversion on a wrong model) would otherwise step their frozen rows to the end, where the
# per-run loop stops at once.
COMPACT_DEAD_FRACTION = 0.25
COMPACT_MIN_MEMBERS = 64


def run_batch(system: System, scenarios: Sequence, objects=None, metrics=None) -> list:
    """One ``RunRecord`` per scenario, each as ``run_system(system, scenario)`` gives it (or, with ``metrics``,
    what a campaign keeps of it).

    Parameters
    ----------
    system : System
        The members' system (configured for the first scenario: ``System.for_scenario``).
    scenarios : sequence of Scenario
        Members with the same control period and run length.
    objects : sequence of RunObjects, optional
        Their built objects (``system.build`` of each, by default).
    metrics : callable, optional
        ``metrics(scenarios, objects, dt, steps) -> accumulator``: keep only what it accumulates step by
        step, and return its ``result(row, meta)`` of every member instead of a record. Each step it is given
        ``add(alive, k, t, x, eta, ref, A_hat, B_hat, diagnostics)`` (the estimates before the step's update)
        and ``add_applied(alive, k, before, after)`` (the inputs' positions before and after step k, from k = 0).

    Raises
    ------
    ValueError
        When the members cannot step together (:func:`batchable`'s reason).
    """
    scenarios = list(scenarios)
    objects = [system.build(sc) for sc in scenarios] if objects is None else list(objects)
    dt_ns, steps = scenarios[0].dt_ns, scenarios[0].steps
    if any(sc.dt_ns != dt_ns or sc.steps != steps for sc in scenarios):
        raise ValueError("scenarios: a batch's members share the control period and the run length")
    why = batchable(system, objects)
    if why is not None:
        raise ValueError(f"scenarios: these members cannot step together: {why}")
    n = len(scenarios)
    dt = dt_ns * 1e-9
    refs = reference_rows(system, scenarios, [o.reference for o in objects], dt_ns, steps)
    plants = [o.plant for o in objects]
    plant = stack_plants(system, [p.plant if actuated(p) else p for p in plants])
    if any(actuated(p) for p in plants):
        plant = ActuatedPlants(plants, plant)
    sensors = None
    if hasattr(type(objects[0].sensors), "stack_rows"):            # a system's own sensors, with a batch form
        sensors = type(objects[0].sensors).stack_rows([o.sensors for o in objects])
    elif any(o.sensors is not None for o in objects):
        sensors = SensorRows([o.sensors for o in objects], system.n, plant.eta.shape[1], plant.applied.shape[1])
    law = type(objects[0].controller).stack_rows([o.controller for o in objects])
    if hasattr(law, "sample_of"):
        law.sample_of = system.sample_of
    X0 = np.stack([np.asarray(o.x0, dtype=float) for o in objects])
    X = X0.copy()
    stepped_alone = plant.inner if isinstance(plant, ActuatedPlants) else plant
    if isinstance(stepped_alone, OneByOne):
        stepped_alone.start(X)
    acc = None if metrics is None else metrics(scenarios, objects, dt, steps)
    compacts = acc is not None and n >= COMPACT_MIN_MEMBERS and all(
        part is None or hasattr(part, "keep_rows") for part in (plant, law, sensors))
    failure = np.full(n, None, dtype=object)
    ends = np.full(n, steps + 1)
    departure = np.full(n, math.nan)
    index = np.arange(n)                   # the member of each row (rows drop out when compacted)
    alive = np.ones(n, dtype=bool)
    done: Dict[int, dict] = {}             # the results of the members dropped so far
    rec = StepRecorder(steps) if acc is None else None

    def meta_of(i: int) -> dict:
        meta = {"scenario": scenarios[i]["scenario.name"], "system": system.name, "dt": dt, "status": "ok",
                "engine": "batched"}
        if not math.isnan(departure[i]):
            meta.update(status="diverged", departure_time=float(departure[i]))
        if failure[i] is not None:
            meta.update(status="failed", failure=failure[i][0], failure_time=failure[i][1])
        meta.update(system.describe(scenarios[i]) if system.describe is not None else {})
        meta.update(objects[i].meta)
        return meta

    for k in range(steps + 1):
        t = k * dt_ns * 1e-9
        R = refs[k]
        finite = np.isfinite(X).all(axis=1)
        if finite.all():
            err = errors(system, X, R)
        else:
            err = np.where(finite, errors(system, np.where(finite[:, None], X, 0.0), R), math.inf)
        with np.errstate(invalid="ignore"):
            out = alive & ~(err <= system.departure)
        if out.any():
            ends[index[out]], departure[index[out]] = k, t
            alive &= ~out
            X = np.where(out[:, None], X0, X)
            plant.reset_rows(np.flatnonzero(out))          # frozen: harmless finite values from here on
            if hasattr(law, "reset_rows"):
                law.reset_rows(np.flatnonzero(out))
            err = np.where(out, 0.0, err)
            if compacts and (~alive).sum() >= COMPACT_DEAD_FRACTION * len(alive) and alive.any():
                for row in np.flatnonzero(~alive):           # a departed member's metrics are final
                    done[int(index[row])] = acc.result(row, meta_of(int(index[row])))
                rows = np.flatnonzero(alive)
                for part in (plant, law, sensors, acc):
                    if part is not None:
                        part.keep_rows(rows)
                refs = np.ascontiguousarray(refs[:, rows])
                X, X0, err, index, alive, R = X[rows], X0[rows], err[rows], index[rows], alive[rows], refs[k]
        if not alive.any():
            break
        eta = plant.eta
        x_seen, eta_seen, applied_seen = X, eta, plant.applied
        if sensors is not None:
            x_seen, eta_seen, applied_seen = sensors.measure(X, eta, applied_seen)
        U = law.command_rows(x_seen, eta_seen, R, t)
        if acc is not None:
            A_before, B_before = law.A_hat.copy(), law.B_hat.copy()
        else:
            rec.put("A_hat", k, law.A_hat)
            rec.put("B_hat", k, law.B_hat)
        law.step_rows(dt, U, applied_seen)
        if acc is not None:
            acc.add(alive, k, t, X, eta, R, A_before, B_before, law.diagnostic_rows())
        else:
            for key, value in (("x", X), ("eta", eta), ("ref", R), ("u", U), ("error", err),
                               ("measured", np.concatenate([x_seen, eta_seen, applied_seen], 1)),
                               ("diagnostics", law.diagnostic_rows())):
                rec.put(key, k, value)
        before, stepping = (plant.applied.copy(), alive.copy()) if acc is not None else (None, None)
        if k < steps:
            X = plant.step(U, dt)
            if isinstance(stepped_alone, OneByOne):
                for i, why in stepped_alone.failures.items():
                    if alive[i]:           # the loop's: the record keeps this step, then the run ends
                        alive[i], ends[index[i]] = False, k + 1
                        failure[index[i]] = (PlantFailure(why).during_step(t), t)
        elif hasattr(plant, "last_command"):
            plant.last_command(U, dt)
        if acc is not None:
            acc.add_applied(stepping, k, before, plant.applied)
        else:
            rec.put("applied", k, plant.applied)
    if acc is not None:
        done.update({int(i): acc.result(row, meta_of(int(i))) for row, i in enumerate(index)})
        return [done[i] for i in range(n)]
    times = np.arange(steps + 1) * dt_ns * 1e-9
    records = []
    for i, o in enumerate(objects):
        end = int(ends[i])
        arrays = {key: rec.member(key, i, end) for key in rec.arrays}
        arrays["t"] = times[:end]
        records.append(RunRecord(A_true=o.A_true, B_true=o.B_true, meta=meta_of(i), **arrays))
    return records
