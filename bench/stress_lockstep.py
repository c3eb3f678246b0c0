"""Many short runs of the separate-process stack at once: is any step, message or run ever lost?

    python bench/stress_lockstep.py [--runs 600] [--parallel 3] [--burners 0]
                                    [--systems aircraft,spacecraft] [--duration 1.0] [--keep DIR]
                                    [-p key:=value ...]

Starts R runs of ``run_all`` (three node processes and the recorder each, the shipped scenario of
each system at ``--duration`` seconds of sim time), P at a time, each on a DDS domain of its own
(run_all's free-domain pick within ``SMRAC_DOMAINS``, 200-231 unless set), with B CPU-bound
burner processes beside them if asked; ``-p`` overrides go to every run (``-p plant.backend:=structured``
flies the spacecraft on our RK4 plant instead of Basilisk's hub). A run counts as

  ok      exit 0, its recording complete (``run.json``: phase complete) and equal, message for
          message, to the first ok run of the same system (a lockstep run is deterministic);
  failed  any other exit status (a watchdog, a node that died, a lost /clock);
  lost    exit 0 but the recording is short or differs from the others.

Every failed or lost run keeps its folder (the nodes' logs, run_all's output, run.mcap) under
``--keep`` (default runs/stress_lockstep/), and so does each system's first ok run (the one the
others are compared with); the other ok runs' folders are removed, and everything if none was bad. Prints a line per
system and one per bad run; exits 1 if any run was bad.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

CONFIGS = {"aircraft": "config/paper_disturbed.yaml", "spacecraft": "config/spacecraft_disturbed.yaml"}


def _recording_digest(mcap: Path) -> str:
    """sha256 over every recorded (log time, topic, bytes), in log-time order."""
    from smrac_ros.tools.mcap_run import iter_raw
    h = hashlib.sha256()
    for t_ns, topic, data in sorted(iter_raw(mcap)):
        h.update(f"{t_ns} {topic} {len(data)}\n".encode())
        h.update(data)
    return h.hexdigest()


class Run:
    """One run_all in separate processes, its output in ``folder``."""

    def __init__(self, system: str, index: int, folder: Path, duration: float, env: dict, overrides=()) -> None:
        self.system, self.index, self.folder = system, index, folder
        folder.mkdir(parents=True)
        self._out = open(folder / "run_all.log", "w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "smrac_ros.tools.run_all", "--config", str(REPO / CONFIGS[system]),
             "--output", str(folder / "out"), "--no-report", "-p", f"scenario.duration:={duration}",
             *[a for o in overrides for a in ("-p", o)]],
            stdout=self._out, stderr=subprocess.STDOUT, env=env, cwd=REPO)
        self.t0 = time.monotonic()

    def outcome(self, reference: dict):
        """('ok' | 'failed' | 'lost', why); ``reference`` holds the first ok digest per system."""
        self._out.close()
        rc = self.proc.returncode
        if rc != 0:
            log = (self.folder / "run_all.log").read_text(errors="replace").strip().splitlines()
            return "failed", f"exit {rc}: {log[-1] if log else '(no output)'}"
        try:
            info = json.loads((self.folder / "out" / "run.json").read_text())
            if info.get("phase") != "complete":
                return "lost", f"exit 0 but the run stopped in phase {info.get('phase')!r}"
            digest = _recording_digest(self.folder / "out" / "run.mcap")
        except (OSError, ValueError) as exc:
            return "lost", f"exit 0 but the recording cannot be read: {exc}"
        first = reference.setdefault(self.system, digest)
        if digest != first:
            return "lost", "exit 0 but the recording differs from the system's first ok run"
        return "ok", ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stress_lockstep", description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=600, help="runs per system (default 600)")
    ap.add_argument("--parallel", type=int, default=3, help="runs at a time (default 3)")
    ap.add_argument("--burners", type=int, default=0, help="CPU-bound processes beside the runs (default 0)")
    ap.add_argument("--systems", default="aircraft,spacecraft", help=f"comma-separated, of {', '.join(CONFIGS)}")
    ap.add_argument("--duration", type=float, default=1.0, help="sim seconds per run (default 1.0)")
    ap.add_argument("--keep", default=str(REPO / "runs" / "stress_lockstep"),
                    help="where failed and lost runs are kept (default runs/stress_lockstep/)")
    ap.add_argument("-p", dest="overrides", action="append", default=[], metavar="KEY:=VALUE",
                    help="a scenario override for every run (ROS -p syntax); repeatable")
    args = ap.parse_args(argv)
    systems = [s for s in args.systems.split(",") if s]
    unknown = [s for s in systems if s not in CONFIGS]
    if unknown or args.runs < 1 or args.parallel < 1 or args.burners < 0 or not args.duration > 0:
        ap.error(f"--systems takes {', '.join(CONFIGS)} (got {args.systems!r}); --runs and --parallel >= 1, "
                 f"--burners >= 0, --duration > 0")
    keep = Path(args.keep) / time.strftime("%Y%m%d-%H%M%S")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_DOMAIN_ID", None)                    # run_all picks a free domain for each run
    env.setdefault("SMRAC_DOMAINS", "200-231")
    env.setdefault("ROS_LOG_DIR", str(keep / "ros_log"))
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.burners)]
    print(f"stress_lockstep: {args.runs} runs per system of {', '.join(systems)}, {args.parallel} at a time, "
          f"{args.burners} burner(s), {args.duration} s of sim each"
          + (f", {' '.join(args.overrides)}" if args.overrides else "") + f"; bad runs kept in {keep}", flush=True)
    bad, reference_folder = 0, {}
    try:
        for system in systems:
            counts, reference, running, started, bad_runs = Counter(), {}, [], 0, []
            t0 = time.monotonic()
            while started < args.runs or running:
                while started < args.runs and len(running) < args.parallel:
                    running.append(Run(system, started, keep / f"{system}_{started:04d}", args.duration, env,
                                       args.overrides))
                    started += 1
                time.sleep(0.05)                   # polling the children; nothing waits on a guess
                for run in [r for r in running if r.proc.poll() is not None]:
                    running.remove(run)
                    kind, why = run.outcome(reference)
                    counts[kind] += 1
                    if kind != "ok":
                        bad_runs.append(f"  {system} run {run.index}: {kind}: {why} (kept in {run.folder})")
                    elif run.folder != reference_folder.setdefault(system, run.folder):
                        shutil.rmtree(run.folder)     # the first ok run stays: what the others are held to
                    done = sum(counts.values())
                    if done % 50 == 0:
                        print(f"stress_lockstep: {system}: {done}/{args.runs} done, {done - counts['ok']} bad",
                              flush=True)
            wall = time.monotonic() - t0
            print(f"stress_lockstep: {system}: {counts['ok']} ok, {counts['failed']} failed, {counts['lost']} lost "
                  f"of {args.runs} runs in {wall:.0f} s ({args.runs / wall:.2f} runs/s, {args.parallel} at a time, "
                  f"{args.burners} burner(s))", flush=True)
            for line in bad_runs:
                print(line, flush=True)
            bad += len(bad_runs)
    finally:
        for b in burners:
            b.kill()
            b.wait()
    if bad == 0 and keep.exists():
        shutil.rmtree(keep)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
