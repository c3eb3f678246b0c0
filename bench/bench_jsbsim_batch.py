"""A JSBSim member's cost in a batch beside JSBSim's own stepping of the same steps, measured in one run.

    python bench/bench_jsbsim_batch.py [--members 20] [--law smrac]

The members are ``config/compare_f16.yaml``'s (JSBSim's F-16, the flight-grade sensors, 20 s at 100 Hz with 4
JSBSim steps a period). Per member:
  build     the member's objects, its trim from the process's cache (a campaign worker's second chunk on: the
            first pays JSBSim's load and the trim once);
  reference its reference's samples (the member's own: the identified model it is flown on is its draw);
  batched   its share of the batch's stepping: the law stacked over the members (the class's batch engine),
            each JSBSim instance stepped on its own through the actuators, sensors and autothrottle;
  bare      JSBSim alone on fresh instances: the same number of ``FGFDMExec.run`` calls, the surfaces written
            before each, nothing else (the floor any driver of JSBSim pays).
The target: batched at most 3x bare.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.aircraft import adapters as airframe  # noqa: E402
from smrac_ros.aircraft import jsbsim_f16 as J  # noqa: E402
from smrac_ros.aircraft.batched import _process_cache  # noqa: E402
from smrac_ros.aircraft.build import build  # noqa: E402
from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.scenario import Scenario  # noqa: E402
from smrac_ros.systems import batch, system_of  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=20)
    ap.add_argument("--law", default="smrac")
    args = ap.parse_args(argv)
    spec = CampaignSpec.from_yaml(REPO / "config" / "compare_f16.yaml")
    scs = [Scenario.from_flat(sc.values, {"controller.law": args.law}) for sc in spec.member_scenarios(range(args.members))]
    cache = _process_cache()
    system = system_of(scs[0])
    warm = [airframe.run_objects(sc, objects=build(sc, cache)) for sc in scs[:2]]
    batch.run_batch(system, scs[:2], warm)                      # JSBSim loaded, references and kernels warm
    t0 = time.perf_counter()
    objects = [airframe.run_objects(sc, objects=build(sc, cache)) for sc in scs]
    t_build = (time.perf_counter() - t0) / len(scs)
    t0 = time.perf_counter()
    batch.reference_rows(system, scs, [o.reference for o in objects], scs[0].dt_ns, scs[0].steps)     # kept by the process
    t_ref = (time.perf_counter() - t0) / len(scs)
    t0 = time.perf_counter()
    records = batch.run_batch(system, scs, objects)
    t_batch = (time.perf_counter() - t0) / len(scs)
    steps = sum(len(r.t) for r in records) / len(records)
    fresh = [build(sc, cache).plant for sc in scs]
    t0 = time.perf_counter()
    for plant in fresh:                                          # JSBSim alone, the same runs
        f = plant.fdm
        for _ in range(int(steps) * plant.substeps):
            for name, v in zip(J.SURFACES, plant.trim_surfaces):
                f[f"smrac/{name}-cmd-rad"] = float(v)
            f.run()
    t_bare = (time.perf_counter() - t0) / len(scs)
    ok = sum(r.meta["status"] == "ok" for r in records)
    print(f"compare_f16.yaml, {args.members} members, law {args.law}, {steps:.0f} control steps each ({ok} in control)")
    print(f"  build (from the process's cache):  {t_build * 1e3:7.0f} ms a member")
    print(f"  reference samples:                 {t_ref * 1e3:7.0f} ms a member")
    print(f"  batched stepping:                  {t_batch * 1e3:7.0f} ms a member")
    print(f"  JSBSim alone, the same runs:       {t_bare * 1e3:7.0f} ms a member")
    print(f"  batched / bare:                    {t_batch / t_bare:7.2f}x   (target <= 3x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
