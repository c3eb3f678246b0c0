"""The spacecraft on Basilisk: SMRAC as shipped against Basilisk's own laws, member for member.

    python bench/spacecraft_compare.py [--seeds 1-20] [--config spacecraft_disturbed.yaml] [--workers 2]
                                       [--output doc/results/spacecraft_compare.md]

Every law flies the same members (perturbation seeds: the true inertia, products of inertia included)
of the shipped case, on the case's plant (Basilisk's hub for ``spacecraft_disturbed.yaml``, Basilisk's
wheels for the ``_wheels`` configs), with the same reference, torque limit and disturbance:

- SMRAC as the config ships it, and with adaptation off (dynamic inversion of the known inertia);
- Basilisk's mrpFeedback with its integral term, with its example's gains (K 3.5, P 30, Ki 0.0002)
  and as ``config/spacecraft_mrp_feedback.yaml`` ships it (``bench/tune_spacecraft.py``'s pick:
  SMRAC's bandwidth, Ki tuned on seeds 1000-1009);
- mrpSteering + rateServoFullNonlinear, the example's gains and as ``spacecraft_mrp_steering.yaml``
  ships it.
- the class's laws on SMRAC's outer loop (INDI, L1, the incremental SMRAC and both adaptive INDIs), as
  ``spacecraft_disturbed.yaml`` ships their gains (``bench/tune_spacecraft.py``'s picks; without wheels only:
  they are not tuned for the wheels).

The baselines' ``controller.*`` keys are taken from their configs and laid over ``--config``: for the
``_wheels`` cases from ``spacecraft_mrp_feedback_wheels.yaml`` and ``spacecraft_mrp_steering_wheels.yaml``
(``bench/tune_spacecraft.py --config spacecraft_disturbed_wheels.yaml``'s picks), with the laws
wheel-aware (the wheels' configuration and speeds connected).

Prints, per law, the members in control, the tracking phase's RMS attitude error (median / worst),
the final error (the largest over the last 10 s; worst member), the peak torque command and the ratio
of each baseline's median tracking RMS to SMRAC's, and writes the same table as Markdown.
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
sys.path.insert(0, str(REPO / "bench"))

from smrac_ros.scenario import Scenario, shipped_config  # noqa: E402
from smrac_ros.spacecraft.simulate import metrics, run  # noqa: E402


def _controller_keys(config: str) -> dict:
    """The ``controller.*`` keys a shipped baseline config sets (its law and tuned gains)."""
    sc = Scenario.from_yaml(shipped_config(config))
    return {k: v for k, v in sc.values.items() if k.startswith("controller.mrp_") or k.startswith("controller.servo_")
            or k == "controller.law"}


def laws(wheels: bool = False) -> dict:
    """Each law's keys; ``wheels``: the baselines as tuned for the wheels (``*_wheels.yaml``)."""
    tail = "_wheels" if wheels else ""
    return {
        "SMRAC (shipped)": {},
        "SMRAC, adaptation off": {"controller.adapt": False},
        "mrpFeedback + integral, example gains": {"controller.law": "mrp_feedback"},
        "mrpFeedback + integral, tuned": _controller_keys(f"spacecraft_mrp_feedback{tail}.yaml"),
        "mrpSteering + servo, example gains": {"controller.law": "mrp_steering"},
        "mrpSteering + servo, tuned": _controller_keys(f"spacecraft_mrp_steering{tail}.yaml"),
        # the class's laws, tuned for the case without wheels (their picks are spacecraft_disturbed.yaml's)
        **({} if wheels else {name: {"controller.law": law} for name, law in CLASS_LAWS.items()}),
    }


CLASS_LAWS = {"INDI, tuned": "indi", "L1, tuned": "l1", "incremental SMRAC, tuned": "incremental_smrac",
              "adaptive INDI (LMS), tuned": "adaptive_indi", "adaptive INDI (least squares), tuned": "rls_indi"}


def _one(job):
    config, over = job
    return metrics(run(Scenario.from_yaml(config, over)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="1-20")
    ap.add_argument("--config", default="spacecraft_disturbed.yaml")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--output", default=None, help="also write the table here (Markdown)")
    args = ap.parse_args(argv)
    lo, hi = (int(v) for v in args.seeds.split("-"))
    seeds = list(range(lo, hi + 1))
    config = shipped_config(args.config)
    sc = Scenario.from_yaml(config)
    t0 = time.time()
    table = {}
    with ProcessPoolExecutor(args.workers) as ex:
        for name, over in laws(wheels=bool(sc["spacecraft.wheels"])).items():
            table[name] = list(ex.map(_one, [(config, dict(over, **{"perturbation.seed": s})) for s in seeds]))
    ref = np.median([r["track_rms_deg"] for r in table["SMRAC (shipped)"]])
    lines = [f"{args.config} on plant.backend {sc['plant.backend']}, perturbation seeds {lo}-{hi} "
             f"({len(seeds)} members, the same under every law). Attitude error [deg]; tracking phase from "
             f"{sc['spacecraft.track_start_s']:.0f} s to {sc['scenario.duration']:.0f} s.", "",
             "| law | in control | tracking RMS, median / worst | final (last 10 s), worst | peak torque [N m] | "
             "median tracking RMS / SMRAC's |", "|---|---:|---:|---:|---:|---:|"]
    for name, rows in table.items():
        ok = [r for r in rows if r["status"] == "ok"]
        rms = [r["track_rms_deg"] for r in ok]
        med = float(np.median(rms)) if rms else float("nan")
        lines.append(f"| {name} | {len(ok)}/{len(rows)} | {med:.4f} / {max(rms) if rms else float('nan'):.4f} | "
                     f"{max(r['final_error_deg'] for r in ok) if ok else float('nan'):.4f} | "
                     f"{max(r['peak_torque_nm'] for r in rows):.3f} | {med / ref:.1f}x |")
    text = "\n".join(lines) + "\n"
    print(text)
    print(f"wall {time.time() - t0:.0f} s")
    if args.output:
        Path(args.output).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
