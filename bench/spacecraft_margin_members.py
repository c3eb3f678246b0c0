"""What sets the spacecraft's time-domain gain margins: a comparison's member flown at its margin and 0.5 dB beyond.

    python bench/spacecraft_margin_members.py --comparison runs/campaign_spacecraft \\
        [--law smrac] [--margin gm_down_torque_1_bounded_db] [--pick min|median]

``--comparison`` is the output folder of ``scripts/campaign --config config/campaign_spacecraft.yaml
-p plant.backend:=structured --runs 200 --compare ...``. The member with the least (or the median)
value of the margin column is flown on our hub at that margin and at 0.5 dB beyond it; each run prints
its status, its largest attitude error and when, and the share of the run and of the slew (10-130 s)
during which the commanded torque sits on the torquer's limit (``spacecraft.torque_max_nm``).
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import numpy as np
import pandas as pd

from smrac_ros.campaign.spec import CampaignSpec
from smrac_ros.scenario import Scenario
from smrac_ros.systems import run_sampled

SLEW_S = (10.0, 130.0)
STEP_DB = 0.5


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--comparison", type=Path, required=True)
    ap.add_argument("--config", default="config/campaign_spacecraft.yaml")
    ap.add_argument("--law", default="smrac")
    ap.add_argument("--margin", default="gm_down_torque_1_bounded_db", help="a gm_* column of the law's gain margins")
    ap.add_argument("--pick", choices=("min", "median"), default="min")
    args = ap.parse_args(argv)
    files = sorted(glob.glob(str(args.comparison / args.law / "chunks" / "gm" / "*.parquet")))
    if not files:
        raise SystemExit(f"{args.comparison / args.law}: no gain margins (chunks/gm) in this comparison")
    margins = pd.concat([pd.read_parquet(f) for f in files]).set_index("member")[args.margin].sort_values()
    member = int(margins.index[0] if args.pick == "min" else margins.index[len(margins) // 2])
    db = float(margins.loc[member])
    channel = args.margin.split("_torque_")[1][0] if "_torque_" in args.margin else None
    sign = 1.0 if "_up_" in args.margin else -1.0
    spec = CampaignSpec.from_yaml(args.config)
    print(f"{args.law}, member {member}: {args.margin} = {db:.1f} dB ({args.pick} of {len(margins)})")
    for at in (db, db + STEP_DB):
        k = 10.0 ** (sign * at / 20.0)
        gain = [k] * 3 if channel is None else [k if j == int(channel) - 1 else 1.0 for j in range(3)]
        sc = Scenario.from_flat(spec.member_scenarios([member])[0].values,
                                {"controller.law": args.law, "plant.backend": "structured", "actuators.gain": gain})
        rec = run_sampled(sc)
        on_limit = np.abs(rec.u) >= 0.999 * np.asarray(sc["spacecraft.torque_max_nm"])
        slew = (rec.t >= SLEW_S[0]) & (rec.t <= SLEW_S[1])
        where = int(np.argmax(rec.error))
        print(f"  {at:4.1f} dB (gain {np.round(gain, 3).tolist()}): {rec.meta['status']}"
              f"{' at %.1f s' % rec.meta['departure_time'] if 'departure_time' in rec.meta else ''}; "
              f"largest error {rec.error[where]:.1f} deg at {rec.t[where]:.0f} s; torque on its limit "
              f"{np.round(on_limit.mean(0), 2).tolist()} of the run, {np.round(on_limit[slew].mean(0), 2).tolist()} of the slew")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
