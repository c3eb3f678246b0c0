"""``campaign``: a Monte Carlo robustness campaign of the SMRAC stack on a Dask cluster.

    campaign [--config config/campaign_paper.yaml] [--runs N] [--output DIR]
             [--scheduler tcp://host:8786 | --workers N] [--resume]
             [--time-delay-margin] [--resilience KEY=v1,v2,...] [--export-member I] [-p key:=value ...]

By default a local Dask cluster of one single-threaded worker process per core runs the chunks;
``--scheduler`` attaches to a running cluster instead (``dask scheduler`` / ``dask worker``, with
this package installed on every worker); ``--workers 0`` runs them in this process, no Dask.
Results stream to ``DIR/chunks`` as each chunk finishes; ``--resume`` runs only what is missing.
``--export-member I`` writes member I's effective scenario (stdout, or the file ``--output``),
which ``run_all --config`` and ``simulate --config`` take.

Exit status: 0 done, 1 a task failed on every retry, 2 bad input (nothing ran), 130 interrupted
(the finished chunks are on disk and in ``members.parquet``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Iterator, List, Optional, Sequence

import yaml

from smrac_ros.campaign import runner
from smrac_ros.campaign.metrics import severity
from smrac_ros.campaign.spec import CampaignError, CampaignSpec
from smrac_ros.campaign.store import CampaignStore
from smrac_ros.campaign.summary import finite_or_none, plots, resilience_plot, summarize
from smrac_ros.scenario import ScenarioError, check_field, fields_of, keys_read, parse_overrides, refusal, shipped_config
from smrac_ros.errors import exits_on_setup_error, fail
from smrac_ros.systems import system_of

CONNECT_TIMEOUT_S = 5.0
CLOSE_TIMEOUT_S = 30.0        # closing a client or a local cluster, given time on a loaded machine
TASK_RETRIES = 3
MIN_CHUNK, MAX_CHUNK = 64, 2000
PER_MEMBER_TASKS = 4
WORKER_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": 2**28, "MALLOC_MMAP_THRESHOLD_": 2**28, "OMP_NUM_THREADS": 1,
                  "OPENBLAS_NUM_THREADS": 1, "MKL_NUM_THREADS": 1}


class EngineError(RuntimeError):
    """The cluster cannot be reached or started (exit 2) or a task failed on every retry (exit 1)."""


def peak_rss_mb() -> float:
    """This process's peak resident memory [MiB].

    VmHWM, the peak of this process image: ``ru_maxrss`` would carry a forking parent's peak
    over exec (a campaign started from a benchmark that had used 2.6 GB reported 2.6 GB).
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Engine:
    """Where chunks run: a Dask cluster (local or remote), or this process (``workers == 0``)."""

    def __init__(self, scheduler: Optional[str], workers: Optional[int]) -> None:
        self.client = self.cluster = None
        self.workers = 1
        if scheduler is None and workers == 0:
            return
        import dask
        from distributed import Client, LocalCluster
        # Workers get one BLAS thread each (as Dask does) and large malloc thresholds: Dask sets
        # MALLOC_TRIM_THRESHOLD_ (64 KiB), which hands freed temporaries back to the kernel and,
        # being set, also freezes glibc's mmap threshold at 128 KiB, so every array of a batch of
        # over ~2000 members is mmapped and unmapped at each use. Measured: a third of a worker's
        # CPU in page faults. config/dask_worker.yaml holds the same for workers started by hand.
        dask.config.set({"distributed.nanny.pre-spawn-environ": dict(WORKER_ENVIRON)})
        if scheduler is not None:
            try:
                self.client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise EngineError(f"--scheduler {scheduler}: cannot reach it within {CONNECT_TIMEOUT_S:.0f} s "
                                  f"({exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
            self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
            return
        n = workers or len(os.sched_getaffinity(0))
        try:
            # no dashboard; the scheduler's HTTP server (health routes) still starts, on a free port:
            # its default 8787 would be taken by any other campaign or Dask on the machine, with a warning
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                        scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR)
        except Exception as exc:   # Dask raises RuntimeError("Nanny failed to start") and others
            raise EngineError(f"cannot start a local Dask cluster of {n} workers ({exc.__class__.__name__}: {exc}); "
                              f"a script that starts one must do so under `if __name__ == '__main__':`") from None
        self.client = Client(self.cluster)
        self.workers = n

    def describe(self) -> str:
        if self.client is None:
            return "in this process (--workers 0)"
        where = "local cluster" if self.cluster is not None else f"cluster {self.client.scheduler.address}"
        return f"Dask {where}, {self.workers} worker(s)"

    def map(self, fn, payload: dict, chunks: Sequence[Sequence[int]], *extra) -> Iterator[dict]:
        """Results of ``fn(payload, chunk, *extra_for_chunk)`` as they finish (any order)."""
        if self.client is None:
            for j, chunk in enumerate(chunks):
                yield fn(payload, chunk, *(e[j] for e in extra))
            return
        from distributed import as_completed
        # once per worker, not per task; a key of its own (hash=False): the same payload scattered
        # again by the next stage would otherwise share the key, and releasing one stage's future
        # cancels the next stage's tasks ("lost dependencies")
        from distributed.client import FutureCancelledError
        scattered = [self.client.scatter([payload], broadcast=True, hash=False)[0]]
        tag = uuid.uuid4().hex[:8]

        def submit(j: int, attempt: int):
            return self.client.submit(fn, scattered[0], list(chunks[j]), *(e[j] for e in extra), retries=TASK_RETRIES,
                                      pure=False, key=f"{fn.__name__}-{chunks[j][0]}-{tag}-{attempt}")
        futures = {submit(j, 0): (j, 0) for j in range(len(chunks))}
        pending = as_completed(list(futures))
        try:
            for fut in pending:
                j, attempt = futures.pop(fut)
                if fut.status == "error":
                    exc = fut.exception()
                    raise EngineError(f"a chunk from member {chunks[j][0]} failed on every retry: "
                                      f"{exc.__class__.__name__}: {exc}")
                try:
                    result = fut.result()
                except FutureCancelledError as exc:
                    # its result went with a worker between finishing and being fetched (seen with a
                    # worker killed mid-campaign: "already forgotten"): the chunk runs again, and its
                    # members are yielded once, from the run that is fetched
                    if attempt >= TASK_RETRIES:
                        raise EngineError(f"a chunk from member {chunks[j][0]} was lost {attempt + 1} times "
                                          f"({exc.reason})") from None
                    # the payload may have gone with that worker too ("lost dependencies"): scatter it again
                    scattered[0] = self.client.scatter([payload], broadcast=True, hash=False)[0]
                    again = submit(j, attempt + 1)
                    futures[again] = (j, attempt + 1)
                    pending.add(again)
                    continue
                fut.release()
                yield result
        finally:
            for fut in futures:
                if not fut.done():
                    fut.cancel()

    def peak_memory_mb(self) -> dict:
        """Peak resident memory of this process and of each worker process [MiB]."""
        out = {"client": peak_rss_mb()}
        if self.client is not None:
            try:
                out["workers"] = sorted(self.client.run(peak_rss_mb).values())
            except Exception:            # a worker gone: its memory is not known
                pass
        return out

    def close(self) -> None:
        """The client, then the cluster, each closed even when the other fails.

        On a busy machine the client's close can time out. The cluster must still close, or its
        scheduler and workers go down at interpreter exit under a client that is still reading,
        which logs a ``CommClosedError`` traceback. What the comms log while they close is shutdown
        noise, not a result: every member is on disk by now. So Dask's loggers are held at
        CRITICAL for the close, and a failure to close is reported in one line."""
        quiet = [logging.getLogger(name) for name in ("distributed", "tornado", "asyncio")]
        levels = [log.level for log in quiet]
        for log in quiet:
            log.setLevel(logging.CRITICAL)
        failed = []
        try:
            for part in (self.client, self.cluster):
                if part is None:
                    continue
                try:
                    part.close(timeout=CLOSE_TIMEOUT_S)
                except Exception as exc:        # TimeoutError, OSError, or Dask's own on a loaded machine
                    failed.append(f"{type(part).__name__}: {type(exc).__name__}")
        finally:
            for log, level in zip(quiet, levels):
                log.setLevel(level)
        if failed:
            print(f"campaign: the Dask cluster did not close cleanly ({'; '.join(failed)}); the results are "
                  "complete", file=sys.stderr)


def chunked(indices: Sequence[int], size: int) -> List[List[int]]:
    return [list(indices[i:i + size]) for i in range(0, len(indices), size)]


def chunk_size(spec: CampaignSpec, todo: int, workers: int, engine_name: str = "batched") -> int:
    """The campaign's chunk_size, or: as few tasks as keep every worker busy, at most 2000 members each.

    A batch gets cheaper per member as it grows (paper members on one core of this machine: 100
    members 32 members/s, 1000 99/s, 10,000 134/s), so the members are split into the fewest
    equal chunks that give every worker the same number of tasks (no worker idles at the end);
    the 2000 cap keeps the progress bar moving and bounds what a killed worker's task redoes.

    Members that run one by one (a simulator's own, or ``--engine sampled``) gain nothing from a large
    chunk: they get ``PER_MEMBER_TASKS`` tasks a worker, so that every worker is busy and the
    members that cost more (a law that flies longer) even out. (One chunk of 32 such members
    kept the second core of this machine idle for a whole comparison.)
    """
    if spec.chunk_size:
        return spec.chunk_size
    if runner.how_members_run(spec.base(), engine_name) != "batched":
        return max(1, math.ceil(todo / (workers * PER_MEMBER_TASKS)))
    tasks = workers * math.ceil(todo / (workers * MAX_CHUNK))
    return max(MIN_CHUNK, math.ceil(todo / tasks))


class Progress:
    """A tqdm bar on stderr: members/s and, with ``passed`` (a campaign's members), the running pass rate; a
    margin's bar has none (its members passed or not in the campaign's run)."""

    def __init__(self, total: int, done: int, passed: Optional[int], desc: str, enabled: bool) -> None:
        from tqdm import tqdm
        self.passed, self.seen = passed, done
        self.bar = tqdm(total=total, initial=done, unit="member", desc=desc, disable=not enabled, file=sys.stderr,
                        dynamic_ncols=True, mininterval=0.5, smoothing=0.1)

    def update(self, n: int, passed: int = 0) -> None:
        self.seen += n
        if self.passed is not None:
            self.passed += passed
            self.bar.set_postfix_str(f"pass {self.passed / max(1, self.seen):.1%}", refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def run_stage(spec: CampaignSpec, store: CampaignStore, engine: Engine, progress: bool, engine_name: str,
              desc: str = "members") -> dict:
    """Run every missing member of the campaign into ``store``; returns timing facts."""
    todo = store.missing(range(spec.runs))
    done = spec.runs - len(todo)
    passed_before = 0
    if done:
        t = store.table("members")
        passed_before = int(sum(t.column("passed").to_pylist()))
    bar = Progress(spec.runs, done, passed_before, desc, progress)
    t0 = time.perf_counter()
    try:
        if todo:
            size = chunk_size(spec, len(todo), engine.workers, engine_name)
            chunks = chunked(todo, size)
            for res in engine.map(runner.run_members, spec.payload(), chunks, [engine_name] * len(chunks)):
                store.write_chunk("members", res["columns"], res["envelope"])
                bar.update(len(res["columns"]["member"]), sum(res["columns"]["passed"]))
                _check_stop()
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    return {"members_run": len(todo), "elapsed_s": elapsed, "members_per_s": len(todo) / elapsed if todo else None}


# a margin's task (``campaign.runner``) and its name on the progress bar
MARGINS = {"tdm": (runner.time_delay_margins, "time-delay margin"), "tlm": (runner.time_delay_margins,
           "sensor-latency margin"), "gm": (runner.gain_margins, "gain margins"),
           "fm": (runner.frequency_margins, "frozen-loop margins")}


def run_tdm(spec: CampaignSpec, store: CampaignStore, engine: Engine, progress: bool, engine_name: str,
            prefix: str = "tdm") -> dict:
    """A margin of every member (chunks of the members table, bisection inside each).

    ``prefix`` "tdm": the input delay (``actuators.delay_steps``); "tlm": the sensor latency; "gm": the
    gain margins at the actuators' input, up and down, each channel and all (``actuators.gain``); "fm": the
    frozen loop's frequency-domain margins, of the first ``campaign.frozen_members`` members only (one member
    at a time, a few seconds each).
    """
    task, label = MARGINS[prefix]
    t = store.table("members")
    done = store.done(prefix)
    first = spec.frozen_members if prefix == "fm" else t.num_rows
    rows = [(m, s == "ok", p) for m, s, p in zip(t.column("member").to_pylist(), t.column("status").to_pylist(),
                                                 t.column("passed").to_pylist()) if m not in done and m < first]
    bar = Progress(min(first, t.num_rows), len(done), None, label, progress)
    t0 = time.perf_counter()
    try:
        if rows:
            size = chunk_size(spec, len(rows), engine.workers, engine_name) if prefix != "fm" else \
                max(1, -(-len(rows) // (4 * engine.workers)))           # one member at a time: keep every worker busy
            chunks = chunked([r[0] for r in rows], size)
            ok = chunked([r[1] for r in rows], size)
            pas = chunked([r[2] for r in rows], size)
            for res in engine.map(task, spec.payload(), chunks, ok, pas,
                                  [engine_name] * len(chunks), [prefix] * len(chunks)):
                store.write_chunk(prefix, res["columns"])
                bar.update(len(res["columns"]["member"]))
                _check_stop()
    finally:
        bar.close()
    return {"members_run": len(rows), "elapsed_s": time.perf_counter() - t0}


def finish(spec: CampaignSpec, store: CampaignStore, complete: bool, facts: dict, worst: bool = True) -> Optional[dict]:
    """members.parquet, the worst members re-simulated, summary.json and the plots (what exists so far)."""
    table = store.consolidate()
    if table is None:
        return None
    extra = {"run": facts}
    if worst and spec.worst_k and complete:
        extra["worst"] = worst_members(spec, table, store.root / "worst")
    summary = finite_or_none(summarize(spec, table, complete, extra))
    if complete:
        from smrac_ros.systems.loop import trace_stride
        dt = spec.base().dt_ns * 1e-9
        summary["plots"] = [str(p.relative_to(store.root)) for p in
                            plots(spec, table, store.envelope(), trace_stride(dt) * dt, store.root / "plots")]
    (store.root / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=False))
    return summary


def worst_members(spec: CampaignSpec, table, outdir: Path) -> List[dict]:
    """The ``worst_k`` members by severity, re-simulated with full time histories into ``outdir``."""
    from smrac_ros.campaign.metrics import metric_names
    from smrac_ros.systems import run_sampled
    from smrac_ros.systems.report import write
    names = ["departed", "departure_time_s", spec.rank_by]
    cols = {n: table.column(n).to_pylist() for n in dict.fromkeys(names) if n in metric_names(spec.base())}
    members = table.column("member").to_pylist()
    ranked = sorted(range(len(members)), key=lambda j: -severity({n: cols[n][j] for n in cols}, spec.rank_by))
    rows = ranked[:spec.worst_k]
    picked = [members[j] for j in rows]
    outdir.mkdir(parents=True, exist_ok=True)
    scenarios = spec.member_scenarios(picked)
    for i in picked:
        (outdir / f"member_{i}.yaml").write_text(export_text(spec, i))
    recs = [run_sampled(sc) for sc in scenarios]
    write(system_of(spec.base()), recs, [f"member {i}" for i in picked], outdir)
    return [{"member": members[j], "status": r.meta["status"], spec.rank_by: cols[spec.rank_by][j]}
            for j, r in zip(rows, recs)]


def export_text(spec: CampaignSpec, i: int) -> str:
    """Member i's effective scenario as a ROS parameters file (run_all / simulate --config)."""
    if not 0 <= i < spec.runs:
        raise CampaignError(f"--export-member: {i} is not a member (0 .. {spec.runs - 1})")
    sc = spec.member_scenarios([i])[0]
    draws = spec.member_overrides([i])[0]
    head = [f"# Member {i} of campaign {spec.name!r} (base {spec.base_source}, master seed {spec.master_seed}, "
            f"sampler {spec.sampler}, {spec.runs} runs).",
            "# Its draws: " + (json.dumps(draws) if draws else "none (member 0 is the base scenario)")]
    return "\n".join(head) + "\n" + sc.to_ros_yaml(only_read=True)


def parse_resilience(text: str, spec: CampaignSpec):
    """``KEY=v1,v2,...`` -> (key, [values]), each value valid for the key."""
    if "=" not in text:
        raise CampaignError(f"--resilience: expected KEY=v1,v2,..., got {text!r}")
    key, vals = text.split("=", 1)
    key = key.strip()
    values = [yaml.safe_load(v) for v in vals.split(",") if v.strip()]
    if len(values) < 2:
        raise CampaignError(f"--resilience {key}: give at least two values, got {vals!r}")
    base = spec.base()
    fields = fields_of(base)                   # a plug-in's own keys sweep like any other
    if key not in fields or key not in keys_read(base.values):
        raise CampaignError(f"--resilience {refusal(key, base.values)}")
    for v in values:
        try:
            check_field(fields[key], v)
        except ScenarioError as exc:
            raise CampaignError(f"--resilience {exc}") from None
        spec.with_overrides({key: v})
    return key, values


def run_variant(spec: CampaignSpec, overrides: dict, name: str, folder: Path, resume: bool, engine: Engine,
                progress: bool, engine_name: str, desc: str):
    """One sub-campaign of ``spec`` with ``overrides`` into ``folder`` (a sweep point, a law's fault case):
    (the sub-campaign, its members table, the stage's timing facts)."""
    sub = spec.with_overrides(overrides, name=name)
    folder.parent.mkdir(parents=True, exist_ok=True)
    store = CampaignStore(folder, sub, resume)
    facts = run_stage(sub, store, engine, progress, engine_name, desc=desc)
    _check_stop()
    return sub, store.consolidate(), facts


def run_resilience(spec: CampaignSpec, key: str, values: list, root: Path, engine: Engine, progress: bool,
                   engine_name: str) -> dict:
    """A campaign per value of ``key``, with and without adaptation; resilience.json and .png."""
    points = []
    for v in values:
        for variant, extra in (("adaptive", {}), ("no_adaptation", {"controller.adapt": False})):
            sub, table, facts = run_variant(spec, {key: v, **extra}, f"{spec.name}.{key}={v}.{variant}",
                                            root / "resilience" / f"{key}={v}" / variant, True, engine, progress,
                                            engine_name, f"{key}={v} {variant}")
            s = summarize(sub, table, True, {"run": facts})
            points.append({"value": v, "variant": variant, "completed": s["completed"], "pass_rate": s["pass_rate"],
                           "pass_rate_ci95": s["pass_rate_ci95"], "metrics": {spec.rank_by: s["metrics"][spec.rank_by]},
                           "departed": s["departed"]})
    out = finite_or_none({"key": key, "rank_by": spec.rank_by, "runs_per_point": spec.runs, "points": points})
    (root / "resilience.json").write_text(json.dumps(out, indent=1, allow_nan=False))
    resilience_plot(key, points, spec.rank_by, root / "resilience.png")
    return out


def run_compare(spec: CampaignSpec, laws: Sequence[str], root: Path, engine: Engine, progress: bool,
                engine_name: str, resume: bool, margins: bool, faults: bool, resilience) -> dict:
    """Every law on the same members (``campaign.compare``): the campaign, its margins, faults, a sweep.

    ``DIR/<law>/`` holds each law's campaign (members.parquet, summary.json, plots/), with
    ``faults/<case>/`` and ``resilience/<key>=<value>/`` below it; ``DIR/comparison.json``,
    ``comparison.md`` and ``plots/`` the comparison.
    """
    from smrac_ros.campaign import compare
    from smrac_ros.systems.loop import trace_stride
    result = {"campaign": spec.name, "members": spec.runs, "laws": {}, "faults": {}, "resilience": None}
    system = system_of(spec.base())
    if system.compare_markdown is None:          # the class's table names the system and its metrics
        result.update(system=system.name, metric_keys=list(system.metric_keys), input_labels=list(system.input_labels))
    tables, envelopes = {}, {}
    for law in laws:
        sub = spec.with_overrides({"controller.law": law}, name=f"{spec.name}.{law}")
        store = CampaignStore(root / law, sub, resume)
        facts = {"members": run_stage(sub, store, engine, progress, engine_name, desc=f"{law}")}
        if margins:
            facts["input_delay_margin"] = run_tdm(sub, store, engine, progress, engine_name, "tdm")
            facts["sensor_latency_margin"] = run_tdm(sub, store, engine, progress, engine_name, "tlm")
            if "actuators.gain" in keys_read(spec.base().values):
                facts["gain_margins"] = run_tdm(sub, store, engine, progress, engine_name, "gm")
            if spec.frozen_members:
                facts["frozen_margins"] = run_tdm(sub, store, engine, progress, engine_name, "fm")
        _check_stop()
        finish(sub, store, True, facts, worst=False)
        tables[law] = store.consolidate()
        envelopes[law] = store.envelope()
        result["laws"][law] = compare.law_row(tables[law], base=spec.base(), frozen_at=spec.frozen_at())
    if faults:
        cases, fault_metric = system.faults_flown()
        for case, over in cases.items():
            result["faults"][case] = {}
            for law in laws:
                folder = root / law / "faults" / case.replace(" ", "_").replace("%", "pct").replace(",", "")
                _sub, table, _facts = run_variant(
                    spec, dict(over, **{"controller.law": law, "faults.time_s": compare.FAULT_TIME_S}),
                    f"{spec.name}.{law}.{case}", folder, resume, engine, progress, engine_name, f"{law}, {case}")
                result["faults"][case][law] = compare.fault_row(table, fault_metric)
    if resilience:
        key, values = resilience
        res = {"key": key, "values": values, "runs": spec.runs, "laws": {}}
        for law in laws:
            points = []
            for v in values:
                _sub, t, _facts = run_variant(spec, {"controller.law": law, key: v}, f"{spec.name}.{law}.{key}={v}",
                                              root / law / "resilience" / f"{key}={v}", resume, engine, progress,
                                              engine_name, f"{law}, {key}={v}")
                points.append({"value": v, "members": t.num_rows,
                               "in_control": int(t.num_rows - sum(t.column("departed").to_pylist())),
                               "passed": int(sum(t.column("passed").to_pylist()))})
            res["laws"][law] = points
        result["resilience"] = res
    compare.write(root, result, system)
    dt = spec.base().dt_ns * 1e-9
    result["plots"] = [str(p.relative_to(root)) for p in
                       compare.plots(root, tables, envelopes, trace_stride(dt) * dt, result["resilience"], system)]
    compare.write(root, result, system)
    return result


_STOP = threading.Event()


def _interrupt(signum, frame):
    """Ctrl-C / SIGTERM: stop. The flag also stops the stage loops should a library swallow the exception."""
    _STOP.set()
    raise KeyboardInterrupt


def _check_stop() -> None:
    if _STOP.is_set():
        raise KeyboardInterrupt


def _laws_of_the_shipped_systems() -> str:
    """``the <name>'s: <law>, ...; ...`` for each shipped system: the laws it flies
    (``class_laws.law_choices``: its own and, on the class's hardware, the class's)."""
    from smrac_ros.systems.class_laws import law_choices
    from smrac_ros.systems.registry import SHIPPED, shipped
    return "; ".join(f"the {name}'s: {', '.join(law_choices(shipped(name)))}" for name in SHIPPED)


@exits_on_setup_error("campaign")
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="campaign", description=__doc__.splitlines()[0])
    ap.add_argument("--config", help="campaign YAML (default: the shipped campaign_paper.yaml)")
    ap.add_argument("--runs", type=int, help="members (overrides campaign.runs)")
    ap.add_argument("--output", help="output directory (default runs/campaign_<name>); with --export-member, a file")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
    ap.add_argument("--workers", type=int, help="local cluster size (default: the cores); 0: no Dask, this process")
    ap.add_argument("--resume", action="store_true", help="continue the campaign in --output (runs what is missing)")
    ap.add_argument("--time-delay-margin", action="store_true", help="also bisect every member's time-delay margin")
    ap.add_argument("--resilience", metavar="KEY=v1,v2,...", help="pass rate against one uncertainty's size, "
                    "with and without adaptation (a campaign per value)")
    ap.add_argument("--export-member", type=int, metavar="I", help="write member I's scenario YAML and exit")
    ap.add_argument("--engine", choices=runner.ENGINES, default="batched",
                    help="batched (default) or sampled: member by member through run_sampled")
    ap.add_argument("-p", dest="overrides", action="append", default=[],
                    help="key:=value override of the base scenario (as run_all -p)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--compare", metavar="LAW,LAW,...", help="fly the same members (same draws, same noise) under "
                    f"each of these laws ({_laws_of_the_shipped_systems()}; a plug-in's: its System.laws and, on the "
                    "class's hardware, the class's): "
                    "their campaigns, both time-delay "
                    "margins (input delay, sensor latency), the fault cases and a sweep (--resilience, default "
                    "perturbation.fraction=0.1,...,0.6); one table (comparison.md) and one set of figures")
    ap.add_argument("--no-margins", action="store_true", help="with --compare: skip the margins (both delays, the gains)")
    ap.add_argument("--no-faults", action="store_true", help="with --compare: skip the fault cases")
    ap.add_argument("--no-resilience", action="store_true", help="with --compare: skip the sweep")
    args = ap.parse_args(argv)
    try:
        if args.workers is not None and args.workers < 0:
            raise CampaignError(f"--workers: expected 0 or more, got {args.workers}")
        if args.workers is not None and args.scheduler:
            raise CampaignError("--workers: sizes the local cluster; with --scheduler the cluster's workers run it")
        spec = CampaignSpec.from_yaml(args.config or shipped_config("campaign_paper.yaml"), runs=args.runs)
        if args.overrides:
            try:
                spec = spec.with_overrides(parse_overrides(args.overrides))
            except ScenarioError as exc:
                raise CampaignError(f"-p {exc}") from None
        if args.export_member is not None:
            text = export_text(spec, args.export_member)
            if args.output:
                Path(args.output).write_text(text)
            else:
                sys.stdout.write(text)
            return 0
        compare_laws = None
        system = system_of(spec.base())
        # the margins delay the system's input and its sensors; a system that reads neither has none
        has_margins = {"actuators.delay_steps", "sensors.latency_steps"} <= keys_read(spec.base().values)
        if not has_margins and args.time_delay_margin:
            raise CampaignError(f"--time-delay-margin: the margins delay a system's actuators and sensors; "
                                f"system {system_of(spec.base()).name} has neither")
        if args.compare is not None:
            from smrac_ros.campaign.compare import parse_laws
            try:
                compare_laws = parse_laws(args.compare, spec.base())
            except ValueError as exc:
                raise CampaignError(str(exc)) from None
        if compare_laws is not None:
            base = spec.base()
            # the default sweep is the system's own uncertainty (System.uncertainty), never a key it does not read
            default_sweep = system.uncertainty
            if default_sweep and default_sweep.split("=")[0] in {d.key for d in spec.dimensions}:
                print(f"campaign: no default sweep: {default_sweep.split('=')[0]} is dispersed in this campaign; "
                      "--resilience KEY=v1,v2,... sweeps another key", flush=True)
                default_sweep = ""
            if args.no_resilience:
                sweep = None
            elif args.resilience or default_sweep:
                sweep = parse_resilience(args.resilience or default_sweep, spec)
            else:
                if not system.uncertainty:
                    print(f"campaign: no default sweep for system {base['system.name']}: it names no uncertainty "
                          "(System.uncertainty); --resilience KEY=v1,v2,... sweeps one of its own keys", flush=True)
                sweep = None
            resilience = None
        else:
            resilience = parse_resilience(args.resilience, spec) if args.resilience else None
        root = Path(args.output or f"runs/{'compare' if compare_laws else 'campaign'}_{spec.name}")
        if args.output is None:
            root.parent.mkdir(parents=True, exist_ok=True)
        if resilience or compare_laws:
            store = None
            if root.is_dir() and any(root.iterdir()) and not args.resume:
                raise CampaignError(f"--output {root}: exists and is not empty; pass --resume to continue it")
            if not root.parent.is_dir():
                raise CampaignError(f"--output {root}: parent {root.parent} does not exist")
            root.mkdir(exist_ok=True)
        else:
            store = CampaignStore(root, spec, args.resume)
    except CampaignError as exc:
        return fail("campaign", exc)
    t_start = time.perf_counter()
    _STOP.clear()
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    engine = None
    try:
        try:
            engine = Engine(args.scheduler, args.workers)
        except EngineError as exc:
            return fail("campaign", exc)
        print(f"campaign {spec.name}: {spec.runs} members {'' if engine.client is None else 'on '}{engine.describe()}, "
              f"{runner.how_members_run(spec.base(), args.engine)} -> {root}", file=sys.stderr)
        progress = not args.no_progress
        if compare_laws:
            out = run_compare(spec, compare_laws, root, engine, progress, args.engine, args.resume,
                              has_margins and not args.no_margins, bool(system.faults_flown()[0]) and not args.no_faults,
                              sweep)
            sys.stdout.write((root / "comparison.md").read_text())
            print(f"campaign: comparison in {root} (comparison.md, comparison.json, plots/, one folder per law)")
            return 0
        if resilience:
            out = run_resilience(spec, resilience[0], resilience[1], root, engine, progress, args.engine)
            for p in out["points"]:
                print(f"  {out['key']}={p['value']} {p['variant']:>13}: pass {p['pass_rate']:.2%} "
                      f"[{p['pass_rate_ci95'][0]:.2%}, {p['pass_rate_ci95'][1]:.2%}]")
            print(f"campaign: resilience curve in {root / 'resilience.png'}")
            return 0
        facts = {"engine": engine.describe(), "members": run_stage(spec, store, engine, progress, args.engine)}
        if args.time_delay_margin:
            facts["time_delay_margin"] = run_tdm(spec, store, engine, progress, args.engine)
        _check_stop()
        facts["wall_s_including_cluster"] = time.perf_counter() - t_start
        facts["peak_memory_mb"] = engine.peak_memory_mb()
        summary = finish(spec, store, True, facts)
        print_summary(summary, root)
        return 0
    except KeyboardInterrupt:
        if store is not None:
            s = finish(spec, store, False, {"interrupted": True}, worst=False)
            n = s["completed"] if s else 0
            print(f"\ncampaign: interrupted; {n} of {spec.runs} members are in {root / 'members.parquet'} "
                  f"(--resume runs the rest)", file=sys.stderr)
        else:
            print("\ncampaign: interrupted", file=sys.stderr)
        return 130
    except EngineError as exc:
        print(f"campaign: {exc}", file=sys.stderr)
        if store is not None:
            finish(spec, store, False, {"failed": str(exc)}, worst=False)
        return 1
    except CampaignError as exc:        # a sub-campaign of --compare or --resilience refused (its --resume)
        return fail("campaign", exc)
    except ScenarioError as exc:        # a member the system cannot build (its cross-field checks, or its own code)
        print(f"campaign: {exc}", file=sys.stderr)
        if store is not None:
            finish(spec, store, False, {"failed": str(exc)}, worst=False)
        return 2
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if engine is not None:
            engine.close()      # never raises: the results are already on disk


def print_summary(s: dict, root: Path) -> None:
    lo, hi = s["pass_rate_ci95"]
    print(f"campaign {s['campaign']}: {s['passed']} of {s['completed']} passed ({s['pass_rate']:.2%}, 95 % CI "
          f"[{lo:.2%}, {hi:.2%}]), {s['departed']} lost control")
    if s.get("zero_failure_reliability"):
        print(f"  {s['zero_failure_reliability']['statement']}")
    if "all.attitude.peak" in s["metrics"]:
        m = s["metrics"]["all.attitude.peak"]
        print(f"  max attitude error: median {m['p50']:.2f} deg, 95th {m['p95']:.2f}, worst {m['max']:.2f}")
    else:                                    # another system: each of its metrics
        for name, m in s["metrics"].items():
            if name not in ("departed", "departure_time_s") and m.get("p50") is not None:
                print(f"  {name}: median {m['p50']:.4g}, 95th {m['p95']:.4g}, worst {m['max']:.4g}")
    if "time_delay_margin" in s:
        t = s["time_delay_margin"]["bounded"]
        if t.get("p50") is not None:
            print(f"  time-delay margin (bounded): min {1e3 * t['min']:.0f} ms, median {1e3 * t['p50']:.0f} ms, "
                  f"{t['censored']} at the search limit")
    run = s["run"]["members"]
    if run["members_per_s"]:
        print(f"  {run['members_run']} members in {run['elapsed_s']:.1f} s ({run['members_per_s']:.0f} members/s); "
              f"{s['run']['wall_s_including_cluster']:.1f} s wall including the cluster")
    print(f"campaign: results in {root} (members.parquet, summary.json, plots/, worst/)")


if __name__ == "__main__":
    sys.exit(main())
