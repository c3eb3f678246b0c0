"""Throughput of the node stack, side by side in one run (the node stack's benchmark).

    python bench/bench_stack.py [--duration 30] [--repeat 5] [--config config/paper_disturbed.yaml]

Measures, one after another on this machine, each in its own process and DDS domain:
  sampled      the in-process sampled-data simulator (no ROS): the math alone
  in-process   run_all --in-process (three nodes + recorder on one EventsExecutor; and with
               SMRAC_EXECUTOR=single, the SingleThreadedExecutor fallback)
  processes    run_all (three node processes + the recorder in run_all)
  floor-*      bench/lockstep_floor.py: the same message pattern on rclpy with no math
  (defaults)   processes and floor-processes again with Fast DDS's default profile instead of
               the stack's config/fastdds_lockstep.xml (what that profile is worth to each)
steps/s counts the stepping phase only (first to last recorded message; startup and discovery
excluded, and printed apart). Peak RSS per process from the kernel (wait4) or the nodes' reports.
The VM's speed drifts by up to 2x over minutes, so the runs are repeated round-robin (every
measurement once per round) and the table gives the median and the range of each; "vs its floor"
is the median of the per-round ratios (stack and floor measured a few seconds apart). The
SingleThreadedExecutor fallback is measured once, after the rounds.
The node stack's targets at 100 Hz: processes >= 1000 steps/s and >= 70 % of floor-processes;
in-process >= 2500 steps/s.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_domain = iter(range(150, 200))


def _env(**extra):
    return dict(os.environ, ROS_DOMAIN_ID=str(next(_domain)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), **extra)


def _run(cmd, **env):
    """Run ``cmd`` (extra environment ``env``); returns its stdout."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(**env), cwd=REPO)
    out, err = p.communicate()
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed ({p.returncode}): {err.strip()[-500:]}")
    return out


def sampled(config, duration):
    code = (f"import time, resource, json\nfrom smrac_ros.scenario import Scenario\n"
            f"from smrac_ros.aircraft.build import build\nfrom smrac_ros.aircraft import system as airframe\nfrom smrac_ros.systems import run_sampled\n"
            f"sc = Scenario.from_yaml({str(config)!r}, {{'scenario.duration': {duration}}})\no = build(sc)\n"
            f"t0 = time.perf_counter(); rec = run_sampled(sc, airframe.run_objects(sc, objects=o)); dt = time.perf_counter() - t0\n"
            f"print(json.dumps({{'steps_per_s': rec.t.size / dt, 'stepping_s': dt,"
            f" 'rss': {{'python': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}}}))")
    return json.loads(_run([sys.executable, "-c", code]).strip().splitlines()[-1])


def run_all(config, duration, in_process, executor="events", dds_profile=None):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "smrac_ros.tools.run_all", "--config", str(config), "--output", str(out),
               "--no-report", "-p", f"scenario.duration:={duration}"] + (["--in-process"] if in_process else [])
        cmd += ["--dds-profile", dds_profile] if dds_profile else []
        _run(cmd, SMRAC_EXECUTOR=executor)
        info = json.loads((out / "run.json").read_text())
    rss = {name: m["peak_rss_mb"] for name, m in info["memory"].items()}
    return {"steps_per_s": info["steps_per_s"], "stepping_s": info["stepping_s"], "wall_s": info["wall_s"], "rss": rss}


def floor(steps, in_process, dds_profile=None):
    cmd = [sys.executable, str(REPO / "bench" / "lockstep_floor.py"), "--steps", str(steps)]
    cmd += ["--dds-profile", dds_profile] if dds_profile else []
    r = json.loads(_run(cmd + (["--in-process"] if in_process else [])).strip().splitlines()[-1])
    return {"steps_per_s": r["steps_per_s"], "stepping_s": r["stepping_s"], "rss": r["peak_rss_mb"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="sim seconds per measurement")
    ap.add_argument("--repeat", type=int, default=5, help="rounds (each measurement once per round)")
    ap.add_argument("--config", default=str(REPO / "config" / "paper_disturbed.yaml"))
    a = ap.parse_args(argv)
    steps = int(round(a.duration * 100))
    from smrac_ros.ros.dds_profile import use_dds_profile
    # chosen once here, as run_all and the floor would choose it; every run inherits it
    profile = use_dds_profile()
    runs = {
        "sampled": lambda: sampled(a.config, a.duration),
        "in-process": lambda: run_all(a.config, a.duration, True),
        "processes": lambda: run_all(a.config, a.duration, False),
        "floor-in-process": lambda: floor(steps, True),
        "floor-processes": lambda: floor(steps, False),
        "processes (Fast DDS defaults)": lambda: run_all(a.config, a.duration, False, dds_profile="none"),
        "floor-processes (Fast DDS defaults)": lambda: floor(steps, False, dds_profile="none"),
    }
    rounds = []
    for i in range(a.repeat):
        rounds.append({name: run() for name, run in runs.items()})
        print(f"round {i + 1}/{a.repeat}: " + ", ".join(f"{n} {r['steps_per_s']:.0f}" for n, r in rounds[-1].items()),
              file=sys.stderr, flush=True)
    single = run_all(a.config, a.duration, True, executor="single")
    for r in rounds:                                     # measured once: the same value in every round
        r["in-process (SingleThreadedExecutor)"] = single
    floors = {"processes": "floor-processes", "in-process": "floor-in-process",
              "processes (Fast DDS defaults)": "floor-processes (Fast DDS defaults)"}
    print(f"{a.duration:.0f} s of sim time at 100 Hz ({steps + 1} steps), {os.cpu_count()} cores, "
          f"median of {a.repeat} round(s) [range]; Fast DDS profile {profile or 'none'} "
          f"unless the row says otherwise\n")
    print("| run | steps/s | x real time | vs its floor | target | peak RSS per process [MB] |")
    print("|---|---:|---:|---:|---|---|")
    targets = {"processes": ">= 1000 and >= 70 % of floor", "in-process": ">= 2500"}
    for name in rounds[0]:
        rates = [r[name]["steps_per_s"] for r in rounds]
        rel = ""
        if name in floors:
            ratios = [r[name]["steps_per_s"] / r[floors[name]]["steps_per_s"] for r in rounds]
            rel = f"{100 * statistics.median(ratios):.0f} % [{100 * min(ratios):.0f}-{100 * max(ratios):.0f}]"
        rss = ", ".join(f"{k} {v:.0f}" for k, v in rounds[-1][name]["rss"].items())
        med = statistics.median(rates)
        print(f"| {name} | {med:.0f} [{min(rates):.0f}-{max(rates):.0f}] | {med / 100:.1f} | {rel} | "
              f"{targets.get(name, '')} | {rss} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
