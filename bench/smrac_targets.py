"""The incremental SMRAC's targets, read from comparison results: does a law beat the best baseline on every column?

    python bench/smrac_targets.py --law incremental_smrac \\
        --structured runs/compare_actuators/comparison.json \\
        --mems runs/compare_actuators_mems/comparison.json \\
        --f16 runs/compare_f16/comparison.json

Each file is the ``comparison.json`` that ``scripts/campaign --compare`` writes. For every column
the best baseline is the baseline law (``--baselines``, default INDI, L1 and both adaptive INDIs, the
laws practitioners fly, those of them the comparison has) with the best value of that column; the target holds when the law is at least as good (the
final error: at most 1.5x the best and at most 0.2 deg; the margins: a minimum of 200 ms too).
A comparison run without a part (``--no-faults`` ...) leaves its targets "not run". Prints one
table per comparison and the count of targets held; exits 0 (a measurement, not a gate).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable, Iterator, List, Optional, Tuple

Row = Tuple[str, str, str, str]           # target, the law's value, the best baseline's, verdict
MARGIN_FLOOR_S = 0.200
FINAL_RATIO, FINAL_CEILING_DEG = 1.5, 0.2
LEARNED_SHARE = 0.95


def _best(laws: dict, baselines: List[str], value: Callable[[dict], Optional[float]], lower: bool):
    """(name, value) of the baseline with the best ``value`` (lower or higher is better)."""
    found = [(name, value(laws[name])) for name in baselines if name in laws]
    found = [(n, v) for n, v in found if v is not None]
    if not found:
        return None, None
    return (min if lower else max)(found, key=lambda nv: nv[1])


def _verdict(ok: Optional[bool]) -> str:
    return "not run" if ok is None else ("holds" if ok else "MISSED")


def _stat(key: str, q: str) -> Callable[[dict], Optional[float]]:
    return lambda row: (row.get(key) or {}).get(q)


def _compare_column(laws, law, baselines, label, key, q, unit, digits) -> Row:
    mine = _stat(key, q)(laws[law])
    name, best = _best(laws, baselines, _stat(key, q), lower=True)
    if mine is None or best is None:
        return label, "-", "-", _verdict(None)
    # a miss by less than the column's rounding is printed with the digits that show it
    while mine > best and f"{mine:.{digits}f}" == f"{best:.{digits}f}" and digits < 6:
        digits += 1
    return (label, f"{mine:.{digits}f} {unit}", f"{best:.{digits}f} {unit} ({name})", _verdict(mine <= best))


def targets(result: dict, law: str, baselines: List[str], activity_only: bool = False) -> Iterator[Row]:
    """The rows of one comparison (``activity_only``: the surface columns alone, for the MEMS run)."""
    laws = result["laws"]
    if law not in laws:
        raise SystemExit(f"--law: {law!r} is not in this comparison (it has {', '.join(laws)})")
    mine = laws[law]
    if not activity_only:
        yield ("in control, every member", f"{mine['in_control']}/{mine['members']}", "-",
               _verdict(mine["in_control"] == mine["members"]))
        sweep = result.get("resilience") or {}
        for i, value in enumerate(sweep.get("values", [])):
            def at(row_list, i=i):
                return row_list[i]["in_control"]
            runs = sweep["laws"]
            if law not in runs:
                yield f"in control at {sweep['key']} {value}", "-", "-", _verdict(None)
                continue
            name, best = _best(runs, baselines, at, lower=False)
            yield (f"in control at {sweep['key']} {value}", str(at(runs[law])), f"{best} ({name})",
                   _verdict(at(runs[law]) >= best))
        for q, lab in (("p50", "median"), ("p99", "99th percentile")):
            yield _compare_column(laws, law, baselines, f"peak attitude error, {lab}", "peak", q, "deg", 2)
        final = _stat("final", "p50")(mine)
        name, best = _best(laws, baselines, _stat("final", "p50"), lower=True)
        if final is None or best is None:
            yield "final error (last 2 s), median", "-", "-", _verdict(None)
        else:
            yield ("final error (last 2 s), median (<= 1.5x, <= 0.2 deg)", f"{final:.3f} deg",
                   f"{best:.3f} deg ({name})", _verdict(final <= FINAL_RATIO * best and final <= FINAL_CEILING_DEG))
    for key, what in (("surface_rate_rms", "surface-rate RMS"), ("rate_limit_time", "time on a rate limit")):
        unit, digits = ("deg/s", 1) if key == "surface_rate_rms" else ("s", 2)
        for q, lab in (("p50", "median"), ("p99", "99th percentile")):
            yield _compare_column(laws, law, baselines, f"{what}, {lab}", key, q, unit, digits)
    if activity_only:
        return
    for key, what in (("input_delay_margin", "input-delay margin"), ("sensor_latency_margin", "sensor-latency margin")):
        m = _stat(key, "min")(mine)
        name, best = _best(laws, baselines, _stat(key, "min"), lower=False)
        if m is None or best is None:
            yield f"{what}, minimum", "-", "-", _verdict(None)
            continue
        yield (f"{what}, minimum (>= 200 ms)", f"{m * 1e3:.0f} ms", f"{best * 1e3:.0f} ms ({name})",
               _verdict(m >= MARGIN_FLOOR_S - 1e-9 and m >= best))
    faults = result.get("faults") or {}
    for case, rows in faults.items():
        if law not in rows:
            yield f"fault: {case}", "-", "-", _verdict(None)
            continue
        name, best = _best(rows, baselines, lambda r: r["in_control"], lower=False)
        yield (f"fault: {case}, in control", str(rows[law]["in_control"]), f"{best} ({name})",
               _verdict(rows[law]["in_control"] >= best))
        for q, lab in (("p50", "median"), ("p99", "99th percentile")):
            yield _compare_column(rows, law, baselines, f"fault: {case}, peak after, {lab}", "peak_after_fault", q,
                                  "deg", 2)
    share = mine.get("B_hat_error_smaller_at_end")
    yield ("|B_hat - B_true| smaller at the end (>= 95 %)", "-" if share is None else f"{100 * share:.0f} %", "-",
           _verdict(None if share is None else share >= LEARNED_SHARE))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", default="incremental_smrac", help="the law under test (a controller.law value)")
    ap.add_argument("--baselines", default="indi,l1,adaptive_indi,rls_indi",
                    help="the laws to beat (dynamic inversion on the wrong model is the straw man the issue retired)")
    ap.add_argument("--structured", type=Path, help="comparison.json of config/compare_actuators.yaml")
    ap.add_argument("--mems", type=Path, help="comparison.json of config/compare_actuators_mems.yaml")
    ap.add_argument("--f16", type=Path, help="comparison.json of config/compare_f16.yaml")
    args = ap.parse_args(argv)
    baselines = [b for b in args.baselines.split(",") if b and b != args.law]
    held = total = 0
    for label, path, activity in (("structured plant, flight-grade sensors", args.structured, False),
                                  ("structured plant, low-cost MEMS sensors", args.mems, True),
                                  ("JSBSim's F-16, flight-grade sensors", args.f16, False)):
        if path is None:
            continue
        try:
            result = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SystemExit(f"{path}: cannot read a comparison.json ({exc})")
        present = [b for b in baselines if b in result["laws"]]
        print(f"\n### {label}: {args.law} against the best of {', '.join(present)} ({result['members']} members)\n")
        print("| target | " + args.law + " | best baseline | |")
        print("|---|---:|---:|---|")
        for row in targets(result, args.law, baselines, activity):
            print("| " + " | ".join(row) + " |")
            if row[3] != "not run":
                total += 1
                held += row[3] == "holds"
    print(f"\n{held} of {total} targets hold")
    return 0


if __name__ == "__main__":
    sys.exit(main())
