"""Members per second of the class's batch engine beside the per-run loop, for the spacecraft and a plug-in,
measured side by side in one run.

    python bench/bench_system_batch.py [--members 1000] [--loop-members 5] [--systems spacecraft,pointmass]

spacecraft: the members of ``config/campaign_spacecraft.yaml`` (300 s each) on our RK4 hub
(``plant.backend: structured``, equal to Basilisk's hub to 1e-12). pointmass: the test folder's plug-in
(``test/support/pointmass_system.py``, 20 s at 50 Hz), its known mass and drag off by 0 to 50 %. Both go
through ``campaign.runner.member_results`` as a campaign's chunk does (build, batch, rows): "batched" for
all members, "sampled" (the loop, one member at a time) for the first ``--loop-members``. The ratio is
the loop's time per member over the batch's.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "test"))

from smrac_ros.campaign import runner  # noqa: E402
from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.scenario import Scenario  # noqa: E402

PLUGIN = {"system.name": "pointmass", "system.module": "support.pointmass_system:pointmass",
          "scenario.duration": 20.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
          "controller.Am_diag": [-1.0] * 3, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 3,
          "controller.Gamma2_diag": [0.01] * 3}


def members(system: str, n: int):
    if system == "spacecraft":
        spec = CampaignSpec.from_yaml(REPO / "config" / "campaign_spacecraft.yaml")
        return [Scenario.from_flat(sc.values, {"plant.backend": "structured"}) for sc in spec.member_scenarios(range(n))]
    return [Scenario.from_flat(dict(PLUGIN, **{"pointmass.error": 0.5 * i / n})) for i in range(n)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=1000)
    ap.add_argument("--loop-members", type=int, default=5)
    ap.add_argument("--systems", default="spacecraft,pointmass")
    args = ap.parse_args(argv)
    for system in args.systems.split(","):
        scs = members(system, args.members)
        runner.member_results(scs[:2], "batched")            # compiled kernels loaded, caches warm, as in a worker
        t0 = time.perf_counter()
        batched = runner.member_results(scs, "batched")
        t_batch = time.perf_counter() - t0
        t0 = time.perf_counter()
        looped = runner.member_results(scs[:args.loop_members], "sampled")
        t_loop = (time.perf_counter() - t0) / args.loop_members
        worst = max(abs(a["row"][k] - b["row"][k]) / max(1.0, abs(b["row"][k]))
                    for a, b in zip(batched, looped) for k in b["row"] if b["row"][k] == b["row"][k])
        passed = sum(r["status"] == "ok" for r in batched)
        print(f"[{system}] {args.members} members, {scs[0]['scenario.duration']:g} s each")
        print(f"  loop (one member at a time):  {1.0 / t_loop:8.2f} members/s   ({t_loop * 1e3:.0f} ms a member)")
        print(f"  batched:                      {args.members / t_batch:8.2f} members/s   ({t_batch:.1f} s in all,"
              f" {passed} in control)")
        print(f"  ratio batched / loop:         {t_loop / (t_batch / args.members):8.1f}x"
              f"   (rows equal to {worst:.1e} on the looped members)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
