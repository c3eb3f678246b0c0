"""The written tuning procedure of the laws beside SMRAC (INDI, L1, the incremental SMRAC, both adaptive INDIs), on seeds
that are never evaluated.

    python bench/tune_laws.py [--seeds 1000-1009] [--config paper_disturbed_actuators.yaml]

Procedure (the same for each law, stated in the manual's comparison page):

1. Case: ``config/paper_disturbed_actuators.yaml`` (the F-16 actuator, the paper's 30 % error, its
   initial errors and disturbance) with the flight-grade sensor preset
   (``config/sensors_flight_grade.yaml``), perturbation and sensor seeds 1000-1009. The
   comparison evaluates seeds below 1000 only.
2. Grid: INDI's filter natural frequency omega_n in {20, 30, 40, 60, 80, 100, 120, 160} rad/s (damping 0.7,
   the usual choice); L1's predictor pole a in {0.3, 1, 3, 10} rad/s by the filter bandwidth w_c
   in {10, 20, 40, 80, 160} rad/s. SMRAC's outer loop (A_m, lambda) is every law's and is not tuned.
   incremental_smrac flies INDI's inner law with INDI's pick of its filters (160 rad/s, passed as
   in each of its settings), so only its estimator is tuned: the fit's filter
   omega_n in {10, 20, 40, 80} rad/s by its forgetting factor in {0.99, 0.995, 0.998, 0.999}
   (extended by step 4 to 5 rad/s and 0.9995). The adaptive INDIs fly INDI's pick of its filters as well and
   tune their estimator of B alone, as the incremental SMRAC does: its own filter pair on the increments
   (``controller.lms_filter_rad_s``, ``controller.rls_indi_filter_rad_s``) omega_n in {INDI's pair, 5, 10,
   20, 40, 80} rad/s, by adaptive_indi's normalised LMS step mu in {0.003, 0.01, 0.03, 0.1, 0.3, 1}, or by
   rls_indi's forgetting factor in {0.99, 0.995, 0.998, 0.999, 0.9995} (extended by step 4 to 0.9998 and
   0.9999). Its prior stays the paper's 30 % (``controller.rls_prior_fraction``: how far the known model is
   off, a statement of the case, not a gain).
3. Score of a setting: every seed in control, else it is out; then the worst peak attitude error
   [deg] + the median final attitude error over the last 2 s [deg] + 0.05 x the median surface-rate
   RMS [deg/s] (so that a setting cannot buy tracking with surface activity the sensors' noise
   drives). The lowest score wins. Settings within ``TIE`` (0.01) of the lowest score are tied; a law
   that learns B breaks the tie by its learned model, on members drawn as the comparison draws
   them: the largest share of ``TIE_MEMBERS`` (120) members of ``config/compare_actuators.yaml``
   under master seed ``TIE_MASTER_SEED`` (777; the comparison evaluates 20261218) whose
   |B_hat - B_true| ends smaller than it starts (the learned-model target), then the lowest median, over
   the seeds, of that end over start. (The first version of this step used the median alone, on
   the ten undispersed seeds, and picked forgetting 0.995, whose estimates end closer to the truth
   for 85 % of the comparison's members.) INDI and L1 learn none: their ties keep the lowest
   score.
4. A winner on the edge of its grid extends that axis once (so INDI's grid went past 100 rad/s to
   120 and 160, L1's w_c past 80 to 160, incremental_smrac's fit filter below 10 to 5 rad/s
   and its forgetting past 0.999 to 0.9995, and rls_indi's forgetting past 0.9995 to 0.9999).

Prints every setting's numbers and the winner of each law, side by side in one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import time

import numpy as np

from smrac_ros.campaign.spec import CampaignSpec
from smrac_ros.scenario import Scenario, shipped_config
from smrac_ros.aircraft.batched import run_batched
from smrac_ros.systems import run_sampled

ESTIMATOR_FILTERS = (0.0, 5.0, 10.0, 20.0, 40.0, 80.0)
GRIDS = {
    "indi": [{"controller.indi_filter_rad_s": w} for w in (20.0, 30.0, 40.0, 60.0, 80.0, 100.0, 120.0, 160.0)],
    "l1": [{"controller.l1_predictor_pole_rad_s": a, "controller.l1_bandwidth_rad_s": wc}
           for a, wc in itertools.product((0.3, 1.0, 3.0, 10.0), (10.0, 20.0, 40.0, 80.0, 160.0))],
    "incremental_smrac": [{"controller.indi_filter_rad_s": 160.0, "controller.rls_filter_rad_s": w,
                           "controller.rls_forgetting": f}
                          for w, f in itertools.product((5.0, 10.0, 20.0, 40.0, 80.0), (0.99, 0.995, 0.998, 0.999, 0.9995))],
    # the estimator's own filter pair as the incremental SMRAC's fit filter (0: INDI's own pair, Smeur's form)
    "adaptive_indi": [{"controller.indi_filter_rad_s": 160.0, "controller.lms_filter_rad_s": w,
                       "controller.lms_gain": mu}
                      for w, mu in itertools.product(ESTIMATOR_FILTERS, (0.003, 0.01, 0.03, 0.1, 0.3, 1.0))],
    "rls_indi": [{"controller.indi_filter_rad_s": 160.0, "controller.rls_indi_filter_rad_s": w,
                  "controller.rls_indi_forgetting": f}
                 for w, f in itertools.product(ESTIMATOR_FILTERS, (0.99, 0.995, 0.998, 0.999, 0.9995, 0.9998, 0.9999))],
}
RATE_WEIGHT = 0.05
TIE = 0.01
LEARNS_B = ("incremental_smrac", "adaptive_indi", "rls_indi")
TIE_CAMPAIGN, TIE_MEMBERS, TIE_MASTER_SEED = "compare_actuators.yaml", 120, 777


def learned_share(law: str, setting: dict) -> float:
    """Share of the tie-break members whose |B_hat - B_true| ends smaller than it starts."""
    spec = CampaignSpec.from_yaml(shipped_config(TIE_CAMPAIGN))
    spec = dataclasses.replace(spec, master_seed=TIE_MASTER_SEED,
                               overrides=dict(spec.overrides, **setting, **{"controller.law": law}))
    results = run_batched(spec.member_scenarios(range(1, TIE_MEMBERS + 1)), keep="metrics")
    return float(np.mean([r["B_hat_error_fro"][1] < r["B_hat_error_fro"][0] for r in results]))


def member_numbers(sc: Scenario):
    """(in control, peak attitude error, final error over the last 2 s [deg], surface-rate RMS [deg/s],
    |B_hat - B_true| at the end over that at the start)."""
    rec = run_sampled(sc)
    e = np.degrees(np.abs(rec.x[:, :3] - rec.ref[:, :3]).max(1))
    last = rec.t >= rec.t[-1] - 2.0
    rate = np.degrees(np.diff(rec.applied, axis=0) / rec.meta["dt"])
    learned = float(np.linalg.norm(rec.B_hat[-1] - rec.B_true) / np.linalg.norm(rec.B_hat[0] - rec.B_true))
    return (rec.meta["status"] == "ok", float(e.max()), float(e[last].max()), float(np.sqrt(np.mean(rate ** 2))),
            learned)


def score(rows) -> float:
    if not all(r[0] for r in rows):
        return float("inf")
    return (max(r[1] for r in rows) + float(np.median([r[2] for r in rows]))
            + RATE_WEIGHT * float(np.median([r[3] for r in rows])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1000-1009", help="first-last (never evaluated: the comparison uses < 1000)")
    ap.add_argument("--config", default="paper_disturbed_actuators.yaml")
    ap.add_argument("--sensors", default="sensors_flight_grade.yaml")
    ap.add_argument("--laws", default="indi,l1")
    args = ap.parse_args()
    lo, hi = (int(v) for v in args.seeds.split("-"))
    files = [shipped_config(args.config), shipped_config(args.sensors)]
    for law in args.laws.split(","):
        t0 = time.time()
        results = []
        for setting in GRIDS[law]:
            rows = [member_numbers(Scenario.from_files(files, dict(setting, **{
                "controller.law": law, "perturbation.seed": s, "sensors.seed": s}))) for s in range(lo, hi + 1)]
            results.append((score(rows), setting, rows))
            print(f"{law} {setting}: in control {sum(r[0] for r in rows)}/{len(rows)}, worst peak "
                  f"{max(r[1] for r in rows):.2f} deg, median final {np.median([r[2] for r in rows]):.3f} deg, "
                  f"median surface rate {np.median([r[3] for r in rows]):.1f} deg/s, median |B_hat - B_true| "
                  f"end / start {np.median([r[4] for r in rows]):.2f}, score {results[-1][0]:.3f}",
                  flush=True)
        lowest = min(r[0] for r in results)
        tied = [r for r in results if r[0] <= lowest + TIE]
        if law in LEARNS_B and math.isfinite(lowest):
            shares = {id(r): learned_share(law, r[1]) for r in tied}
            for r in tied:
                print(f"  tie-break {r[1]}: B_hat error smaller at the end on {100 * shares[id(r)]:.1f} % of "
                      f"{TIE_MEMBERS} dispersed members", flush=True)
            best = min(tied, key=lambda r: (-shares[id(r)], float(np.median([m[4] for m in r[2]])), r[0]))
        else:
            best = min(results, key=lambda r: r[0])
        print(f"== {law}: {best[1]} (score {best[0]:.3f}, {len(tied)} setting(s) within {TIE} of the lowest "
              f"{lowest:.3f}; {time.time() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
