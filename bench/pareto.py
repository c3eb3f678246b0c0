"""Tracking against the surfaces' work, one curve per law: each law's bandwidth swept, the laws judged at equal activity.

    python bench/pareto.py [--config config/compare_actuators.yaml] [--runs 300]
                           [--laws smrac,indi,l1,incremental_smrac,adaptive_indi,rls_indi]
                           [--scales 0.5,0.666667,1,1.33333,...] [--output doc/results/pareto]

**The bandwidth.** Every law here flies SMRAC's outer loop (y = s' + lam s, and the inner law is asked for
y' = A_m y), so two poles set how hard each of them works: A_m and lam, the rates at which the rate error
and the attitude error are to decay. They are scaled together by k: A_m = k A_m0, lam = k lam0 (the
campaign's own, A_m0 = -3 I, lam0 = 1.5 rad/s in the comparison: its outer-loop bandwidth a = -A_m = 3 k
rad/s). The written range is k in {1/2, 2/3, 1, 4/3, 5/3, 2, 7/3, 8/3, 3, 4} (a = 1.5, 2, 3, 4, ..., 9, 12
rad/s: 1-rad/s steps where the laws reach their limit); each law's own tuning (INDI's filters, L1's filter and
predictor, the fits' filters and forgetting) stays at ``bench/tune_laws.py``'s pick. Dynamic inversion is left out: a third of its members depart at the shipped
gain.

**The members.** The first ``--runs`` members of the comparison's campaign (``config/compare_actuators.yaml``:
the F-16's actuator, flight-grade sensors, the paper's dispersions), the same members and noise draws for every
law and bandwidth, flown by the campaign's batch engine.

**What it prints.** For every law and bandwidth: members in control, the median surface-rate RMS [deg/s], the
median and 99th-percentile peak attitude error, the median final error (last 2 s) and the median attitude RMS
in the turn [deg]. Then the laws at equal activity: each law's curve, piecewise linear in the median
surface-rate RMS between its scales (the best reading where it passes a level twice), read at every whole deg/s
that at least half of the laws reach with all members in control ("-": this law does not). The figure
``<output>.png`` draws the three curves; ``<output>.json`` holds the numbers (``--from-json`` prints and draws
them again without flying).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.campaign.runner import member_results  # noqa: E402
from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.scenario import Scenario  # noqa: E402

LAWS = ("smrac", "indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi")
SCALES = (0.5, 2 / 3, 1.0, 4 / 3, 5 / 3, 2.0, 7 / 3, 8 / 3, 3.0, 4.0)
ACTIVITY, PEAK, FINAL, TURN = "surface_rate_rms_dps", "all.attitude.peak", "last_2s.attitude.peak", "turn.attitude.rms"
CHUNK = 500                  # members in one batch


def point(scenarios, law: str, k: float) -> dict:
    """One law with its outer loop scaled by ``k`` on ``scenarios``: its members' activity and errors, percentiles
    over the members in control (a member that departs counts against the law in ``in_control`` and is left out
    of the rest). ``bandwidth_rad_s``: the outer loop's a = -A_m (its slowest diagonal entry)."""
    flown = [Scenario.from_flat(sc.values, {"controller.law": law,
                                            "controller.Am_diag": [k * v for v in sc["controller.Am_diag"]],
                                            "controller.lam": k * sc["controller.lam"]}) for sc in scenarios]
    a = -max(flown[0]["controller.Am_diag"])
    rows = []
    for start in range(0, len(flown), CHUNK):
        rows += member_results(flown[start:start + CHUNK])
    ok = [r["row"] for r in rows if r["status"] == "ok"]
    col = {k: np.array([r[k] for r in ok], dtype=float) for k in (ACTIVITY, PEAK, FINAL, TURN)}
    if not ok:
        return {"law": law, "bandwidth_rad_s": a, "members": len(rows), "in_control": 0}
    return {"law": law, "bandwidth_rad_s": a, "members": len(rows), "in_control": len(ok),
            "activity_p50": float(np.median(col[ACTIVITY])), "activity_p99": float(np.percentile(col[ACTIVITY], 99)),
            "peak_p50": float(np.median(col[PEAK])), "peak_p99": float(np.percentile(col[PEAK], 99)),
            "final_p50": float(np.median(col[FINAL])), "turn_rms_p50": float(np.median(col[TURN]))}


def at_activity(curve, level: float, key: str):
    """``key`` of a law's curve (points in order of bandwidth) read at median activity ``level``: linear between
    neighbouring bandwidths whose activities bracket it, the best of them where the curve passes the level more than
    once (the law's front); None where it does not reach the level with every member in control."""
    pts = [p for p in curve if p["in_control"] == p["members"]]
    found = []
    for lo, hi in zip(pts, pts[1:]):
        x0, x1 = lo["activity_p50"], hi["activity_p50"]
        if min(x0, x1) <= level <= max(x0, x1) and x0 != x1:
            w = (level - x0) / (x1 - x0)
            found.append(lo[key] + w * (hi[key] - lo[key]))
    return min(found) if found else None


def levels_of(curves: dict, step: float = 1.0) -> list:
    """The activity levels the laws are read at: the whole multiples of ``step`` deg/s at which at least half of the
    laws' curves can be read (:func:`at_activity`)."""
    xs = [p["activity_p50"] for c in curves.values() for p in c if p["in_control"] == p["members"]]
    grid = np.arange(math.ceil(min(xs) / step) * step, max(xs) + step / 2, step)
    return [float(v) for v in grid
            if 2 * sum(at_activity(c, v, "final_p50") is not None for c in curves.values()) >= len(curves)]


def equal_activity_table(curves: dict) -> list:
    """The laws at equal activity, as Markdown lines: at each level, each law's 99th-percentile peak, median final
    error and median turn RMS [deg] ("-": its curve does not reach that activity)."""
    levels = levels_of(curves)
    lines = ["| law | " + " | ".join(f"{v:g} deg/s" for v in levels) + " |", "|---|" + "---:|" * len(levels)]
    for law, c in curves.items():
        cells = []
        for v in levels:
            got = [at_activity(c, v, key) for key in ("peak_p99", "final_p50", "turn_rms_p50")]
            cells.append("-" if got[0] is None else f"{got[0]:.2f} / {got[1]:.3f} / {got[2]:.2f}")
        lines.append(f"| {law} | " + " | ".join(cells) + " |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(REPO / "config" / "compare_actuators.yaml"))
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--scales", default=",".join(f"{k:.6g}" for k in SCALES))
    ap.add_argument("--output", default=str(REPO / "doc" / "results" / "pareto"))
    ap.add_argument("--from-json", default="", help="read the curves of an earlier run's <output>.json instead of flying")
    args = ap.parse_args(argv)
    out = Path(args.output)
    t0 = time.perf_counter()
    if args.from_json:
        stored = json.loads(Path(args.from_json).read_text())
        curves, runs, config, scales = stored["curves"], stored["runs"], stored["config"], stored["scales"]
        base = stored.get("base", {})
    else:
        laws = [w for w in args.laws.split(",") if w]
        scales = sorted(float(v) for v in args.scales.split(","))
        runs, config = args.runs, Path(args.config).name
        spec = CampaignSpec.from_yaml(args.config, runs=runs)
        scenarios = spec.member_scenarios(list(range(runs)))
        base = {"Am_diag": scenarios[0]["controller.Am_diag"], "lam": scenarios[0]["controller.lam"]}
        curves = {law: [point(scenarios, law, k) for k in scales] for law in laws}
    print(f"{runs} members of {config}; A_m = k {base.get('Am_diag')}, lam = k {base.get('lam')}, "
          f"k in {[round(k, 4) for k in scales]}\n")
    print("| law | a [rad/s] | in control | surface-rate RMS p50 [deg/s] | peak p50 / p99 [deg] | final p50 [deg] "
          "| turn RMS p50 [deg] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for law, c in curves.items():
        for p in c:
            a = p["bandwidth_rad_s"]
            if p["in_control"]:
                print(f"| {law} | {a:.3g} | {p['in_control']}/{p['members']} | {p['activity_p50']:.2f} | "
                      f"{p['peak_p50']:.2f} / {p['peak_p99']:.2f} | {p['final_p50']:.3f} | {p['turn_rms_p50']:.2f} |")
            else:
                print(f"| {law} | {a:.3g} | 0/{p['members']} | - | - | - | - |")
    print("\nAt equal activity (median surface-rate RMS; each law's curve with every member in control, read between "
          "its bandwidths): 99th-percentile peak / median final / median turn RMS [deg]\n")
    print("\n".join(equal_activity_table(curves)))
    print(f"\n{time.perf_counter() - t0:.0f} s")

    out.parent.mkdir(parents=True, exist_ok=True)
    if not args.from_json:
        out.with_suffix(".json").write_text(json.dumps({"runs": runs, "config": config, "scales": scales, "base": base,
                                                        "curves": curves}, indent=1))
    _figure(curves, out.with_suffix(".png"))
    print(f"{out.with_suffix('.png')}, {out.with_suffix('.json')}")
    return 0


def _figure(curves: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for law, c in curves.items():
        pts = [p for p in c if p["in_control"] == p["members"]]
        x = [p["activity_p50"] for p in pts]
        for ax, key in zip(axes, ("peak_p99", "final_p50", "turn_rms_p50")):
            line, = ax.plot(x, [p[key] for p in pts], "o-", label=law, ms=4)
            for p in pts:
                ax.annotate(f"{p['bandwidth_rad_s']:.3g}", (p["activity_p50"], p[key]), fontsize=6,
                            xytext=(2, 2), textcoords="offset points", color=line.get_color())
    axes[0].set_ylabel("peak attitude error, 99th percentile [deg]")
    axes[1].set_ylabel("final attitude error (last 2 s), median [deg]")
    axes[2].set_ylabel("attitude RMS in the turn, median [deg]")
    for ax in axes:
        ax.set_yscale("log")
    for ax in axes:
        ax.set_xlabel("surface-rate RMS, median [deg/s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Each law's outer loop scaled: labels its bandwidth a = -A_m [rad/s] (lam = a / 2); members all in control")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
