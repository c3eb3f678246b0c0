"""Steps/s of the JSBSim backend beside the structured plant, in-process and in separate processes, in one run.

    python bench/bench_jsbsim.py [--duration 20]

For each backend (the structured plant through the F-16's actuators, ``smrac_actuators``, and
JSBSim's F-16, ``f16_smrac``: the same law, the paper's hedged one, gains and actuator model):
  sampled      ``run_sampled`` in this process (no ROS): the plant and the law alone
  in-process   ``run_all --in-process`` (three nodes + recorder on one executor), from run.json
  processes    ``run_all`` (three node processes), from run.json
steps/s counts the stepping only (run.json's ``steps_per_s``; startup and discovery excluded).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.aircraft import system as airframe
from smrac_ros.scenario import Scenario  # noqa: E402
from smrac_ros.aircraft.build import build  # noqa: E402
from smrac_ros.systems import run_sampled  # noqa: E402

CONFIGS = {"structured": "smrac_actuators.yaml", "jsbsim": "f16_smrac.yaml"}
_domain = iter(range(200, 230))


def _stack(config: str, duration: float, in_process: bool) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "smrac_ros.tools.run_all", "--config", str(REPO / "config" / config), "--output",
               str(Path(tmp) / "run"), "--no-report", f"-pscenario.duration:={duration}"] + (["--in-process"] if in_process else [])
        env = dict(os.environ, ROS_DOMAIN_ID=str(next(_domain)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"run_all failed ({config}): {r.stderr[-2000:]}")
        return json.loads((Path(tmp) / "run" / "run.json").read_text())["steps_per_s"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args(argv)
    rows = {}
    for backend, config in CONFIGS.items():
        sc = Scenario.from_yaml(REPO / "config" / config, {"scenario.duration": args.duration})
        o = build(sc)                                    # identification and trim outside the timing
        t0 = time.perf_counter()
        rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
        sampled = len(rec.t) / (time.perf_counter() - t0)
        rows[backend] = (sampled, _stack(config, args.duration, True), _stack(config, args.duration, False))
    print(f"{args.duration:g} s of the disturbed turn at 100 Hz through the F-16's actuators; steps/s")
    print(f"{'':12s} {'structured':>12s} {'jsbsim':>12s} {'jsbsim / structured':>20s}")
    for j, name in enumerate(("sampled", "in-process", "processes")):
        s, js = rows["structured"][j], rows["jsbsim"][j]
        print(f"{name:12s} {s:12.0f} {js:12.0f} {js / s:20.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
