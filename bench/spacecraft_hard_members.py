"""The spacecraft campaign's hardest members under every law: where SMRAC tracks worse than a threshold.

    python bench/spacecraft_hard_members.py --members runs/campaign_spacecraft/members.parquet
                                           [--threshold 0.1] [--workers 2] [--output MD]

Reads the members table of ``scripts/campaign --config config/campaign_spacecraft.yaml``, picks the
members whose SMRAC tracking RMS is above ``--threshold`` deg (or that failed), and flies each of them
again (the same scenario, ``CampaignSpec.member_scenarios``) under SMRAC, Basilisk's mrpFeedback and
mrpSteering (tuned, as the campaign's overrides give them) and the inversion of the known model.
Prints one row a member: tracking RMS / final error / peak error [deg] of each law (LOST: it lost
control), then the counts, and writes the same as Markdown.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.scenario import Scenario, shipped_config  # noqa: E402
from smrac_ros.spacecraft.simulate import metrics, run  # noqa: E402

LAWS = ("smrac", "mrp_feedback", "mrp_steering", "dynamic_inversion")


def _one(job):
    member, law = job
    spec = CampaignSpec.from_yaml(shipped_config("campaign_spacecraft.yaml"))
    sc = spec.member_scenarios([member])[0]
    return member, law, metrics(run(Scenario.from_flat(sc.values, {"controller.law": law})))


def main(argv=None) -> int:
    import pyarrow.parquet as pq
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--members", required=True, help="the campaign's members.parquet")
    ap.add_argument("--threshold", type=float, default=0.1, help="SMRAC tracking RMS above which a member is hard [deg]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--output", help="also write the table here (Markdown)")
    args = ap.parse_args(argv)
    t0 = time.time()
    t = pq.read_table(args.members).to_pydict()
    hard = sorted(m for m, r, p in zip(t["member"], t["track_rms_deg"], t["passed"])
                  if not (r is not None and r <= args.threshold and p))
    with ProcessPoolExecutor(args.workers) as ex:
        out = list(ex.map(_one, [(m, law) for m in hard for law in LAWS]))
    rows: dict = {}
    for m, law, r in out:
        rows.setdefault(m, {})[law] = r

    def cell(r):
        return ("LOST " if r["status"] != "ok" else "") + (f"{r['track_rms_deg']:.3f} / {r['final_error_deg']:.3f} / "
                                                            f"{r['peak_error_deg']:.1f}")
    s, f = "smrac", "mrp_feedback"
    lines = [f"The {len(hard)} of {len(t['member'])} members of `campaign_spacecraft.yaml` whose SMRAC tracking RMS is above "
             f"{args.threshold} deg or that failed, flown again under every law (tracking RMS / final / peak error [deg]).", "",
             "| member | " + " | ".join(LAWS) + " |", "|---|" + "---:|" * len(LAWS)]
    lines += [f"| {m} | " + " | ".join(cell(r[law]) for law in LAWS) + " |" for m, r in rows.items()]
    lines += ["", f"SMRAC's peak error above mrpFeedback's on {sum(r[s]['peak_error_deg'] > r[f]['peak_error_deg'] for r in rows.values())}, "
                  f"its tracking RMS above on {sum(r[s]['track_rms_deg'] > r[f]['track_rms_deg'] for r in rows.values())} "
                  f"(medians {np.median([r[s]['track_rms_deg'] for r in rows.values()]):.2f} and "
                  f"{np.median([r[f]['track_rms_deg'] for r in rows.values()]):.2f} deg); within 0.05 deg at the end: SMRAC "
                  f"{sum(r[s]['final_error_deg'] <= 0.05 for r in rows.values())}, mrpFeedback "
                  f"{sum(r[f]['final_error_deg'] <= 0.05 for r in rows.values())}; mrpSteering lost control on "
                  f"{sum(r['mrp_steering']['status'] != 'ok' for r in rows.values())}."]
    text = "\n".join(lines) + "\n"
    print(text)
    print(f"wall {time.time() - t0:.0f} s")
    if args.output:
        Path(args.output).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
