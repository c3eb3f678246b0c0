"""Campaign throughput: the per-run loop against the batch, on one worker and on all cores, in one run.

    python bench/bench_campaign.py [--config config/campaign_paper.yaml] [--sizes 1,10,100,1000,10000]
                                   [--duration 20] [--loop-members 3]

Member-steps/s of
- the per-run loop: ``run_sampled`` member after member (the definition of a run);
- the batch on one worker: ``run_batched(keep="metrics")`` of N members of the campaign in this
  process (build, reference and stepping included), for every N of --sizes;
- the batch on all cores: the same N members as the campaign's chunks on a local Dask cluster
  of one worker per core, started once (as the campaign command splits them);
- the campaign command on all cores: ``scripts/campaign`` on a fresh local Dask cluster (cluster
  start, chunking, Parquet, summary, plots and the worst members included), for N >= 1000,
  with the peak resident memory of the client and of each worker (flat in N: a chunk's members
  are bounded, and no time history is kept beyond the worst k).
Ratios are against the per-run loop measured in the same run.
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

from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.aircraft.batched import run_batched  # noqa: E402
from smrac_ros.systems import run_sampled  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(REPO / "config" / "campaign_paper.yaml"))
    ap.add_argument("--sizes", default="1,10,100,1000,10000")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of flight per member")
    ap.add_argument("--loop-members", type=int, default=3)
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    spec = CampaignSpec.from_yaml(args.config, runs=max(sizes + [args.loop_members + 1]))
    spec = spec.with_overrides({"scenario.duration": args.duration})
    steps = spec.base().steps
    print(f"{Path(args.config).name}: members of {args.duration:g} s ({steps} steps), {os.cpu_count()} cores")

    members = spec.member_scenarios(list(range(1, args.loop_members + 1)))
    t0 = time.perf_counter()
    for sc in members:
        run_sampled(sc)
    loop = args.loop_members * steps / (time.perf_counter() - t0)
    print(f"{'per-run loop (run_sampled)':34s} {loop:12,.0f} member-steps/s   1.0x")

    run_batched(spec.member_scenarios([1]), keep="metrics")          # the worker's reference cache, as in a campaign
    for n in sizes:
        scs = spec.member_scenarios(list(range(1, n + 1)))
        t0 = time.perf_counter()
        run_batched(scs, keep="metrics")
        rate = n * steps / (time.perf_counter() - t0)
        print(f"{'batch, one worker, N = ' + format(n, ','):34s} {rate:12,.0f} member-steps/s {rate / loop:6.1f}x"
              f"   ({rate / steps:6.1f} members/s)")

    from smrac_ros.campaign import runner
    from smrac_ros.tools.campaign import Engine, chunk_size, chunked
    engine = Engine(None, None)
    try:
        payload = spec.payload()
        list(engine.map(runner.run_members, payload, [[1], [2]]))            # every worker's reference cache
        for n in sizes:
            todo = list(range(1, n + 1))
            chunks = chunked(todo, chunk_size(spec, n, engine.workers))
            t0 = time.perf_counter()
            list(engine.map(runner.run_members, payload, chunks))
            rate = n * steps / (time.perf_counter() - t0)
            print(f"{'batch, all cores, N = ' + format(n, ','):34s} {rate:12,.0f} member-steps/s {rate / loop:6.1f}x"
                  f"   ({rate / steps:6.1f} members/s; {len(chunks)} chunk(s) on {engine.workers} workers)")
    finally:
        engine.close()

    for n in [s for s in sizes if s >= 1000]:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            r = subprocess.run([str(REPO / "scripts" / "campaign"), "--config", args.config, "--runs", str(n),
                                "--output", str(Path(tmp) / "out"), "--no-progress",
                                "-p", f"scenario.duration:={args.duration}"], capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if r.returncode != 0:
                print(r.stderr, file=sys.stderr)
                return 1
            s = json.loads((Path(tmp) / "out" / "summary.json").read_text())
            run = s["run"]
            mem = run["peak_memory_mb"]
            rate = n * steps / wall
            print(f"{'campaign, all cores, N = ' + format(n, ','):34s} {rate:12,.0f} member-steps/s {rate / loop:6.1f}x"
                  f"   {wall:5.1f} s wall (command, cluster start to plots); members {run['members']['elapsed_s']:.1f} s; "
                  f"peak RSS client {mem['client']:.0f} MiB, workers {', '.join(f'{w:.0f}' for w in mem.get('workers', []))} MiB;"
                  f" pass {s['pass_rate']:.2%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
