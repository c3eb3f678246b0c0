"""Members per second: the batched simulator beside run_sampled, measured side by side in one run.

    python bench/bench_batched.py [--members 400] [--config config/paper_disturbed_actuators.yaml]
                                  [--params-file FRAGMENT] [--laws smrac,indi,l1,dynamic_inversion]

Every member is the config with its own perturbation seed (20 s of flight each). The per-run loop
is timed on the first 5 members, two ways: ``run_sampled(sc)`` as a user's loop calls it (each run
builds its own reference), and ``sampled_member`` as a campaign's ``--engine sampled`` calls it (the
reference and gains from the process's cache, as the batch has them). run_batched is timed on all
of them at once (build, reference and stepping), keeping full records, then keeping only the
metrics (what a campaign keeps). Ratios are against the user's loop, with the cached loop's beside.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.scenario import Scenario  # noqa: E402
from smrac_ros.aircraft.batched import run_batched, sampled_member  # noqa: E402
from smrac_ros.systems import run_sampled  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=400)
    ap.add_argument("--config", default=str(REPO / "config" / "paper_disturbed_actuators.yaml"))
    ap.add_argument("--params-file", dest="fragments", action="append", default=[],
                    help="a parameters file layered over --config (e.g. config/sensors_flight_grade.yaml)")
    ap.add_argument("--laws", default="smrac", help="comma-separated controller.law values, each measured in turn")
    args = ap.parse_args(argv)
    print(f"{Path(args.config).name} {' '.join(Path(f).name for f in args.fragments)}, {args.members} members")
    for law in args.laws.split(","):
        members = [Scenario.from_files([args.config] + args.fragments, {"perturbation.seed": s, "sensors.seed": s,
                                                                         "controller.law": law})
                   for s in range(args.members)]
        t0 = time.perf_counter()
        for sc in members[:5]:
            run_sampled(sc)
        sampled = 5 / (time.perf_counter() - t0)
        sampled_member(members[5])                       # the cache now holds this reference
        t0 = time.perf_counter()
        for sc in members[:5]:
            sampled_member(sc, "metrics")
        cached = 5 / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        records = run_batched(members)
        batched = len(members) / (time.perf_counter() - t0)
        lost = sum(r.meta["status"] != "ok" for r in records)
        del records
        t0 = time.perf_counter()
        run_batched(members, keep="metrics")
        metrics = len(members) / (time.perf_counter() - t0)
        print(f"[{law}] {members[0]['scenario.duration']:.0f}-s members")
        print(f"run_sampled:                   {sampled:7.2f} members/s")
        print(f"sampled_member (cached ref.):  {cached:7.2f} members/s")
        print(f"run_batched (records):         {batched:7.2f} members/s   ({batched / sampled:.1f}x, {batched / cached:.1f}x "
              f"the cached loop; {lost} diverged)")
        print(f"run_batched (metrics only):    {metrics:7.2f} members/s   ({metrics / sampled:.1f}x, {metrics / cached:.1f}x "
              f"the cached loop)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
