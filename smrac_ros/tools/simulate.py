"""``simulate``: run scenarios in-process (sampled-data, no ROS) and write the report.

    simulate [--config FILE ...] [--output DIR] [-p key:=value ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from smrac_ros.scenario import Scenario, ScenarioError, parse_overrides, shipped_config
from smrac_ros.sim.build import build
from smrac_ros.sim.sampled import run_sampled
from smrac_ros.tools.report import metrics_table, phases, write_report

DEFAULT_CONFIGS = [shipped_config("paper_disturbed.yaml"), shipped_config("paper_no_adaptation.yaml")]


def run_with_phases(sc: Scenario):
    """Sampled-data run plus its phase masks."""
    objects = build(sc)
    rec = run_sampled(sc, objects)
    pm = phases(rec.t, sc["maneuver.roll_in_start"], sc["maneuver.roll_duration"], objects.maneuver.roll_out_start)
    return rec, pm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="simulate", description=__doc__.splitlines()[0])
    ap.add_argument("--config", action="append", help="scenario YAML (repeat to overlay runs)")
    ap.add_argument("--output", default="runs/simulate", help="output directory")
    ap.add_argument("-p", dest="overrides", action="append", default=[], help="key:=value override")
    args = ap.parse_args(argv)
    try:
        overrides = parse_overrides(args.overrides)
        scenarios = [Scenario.from_yaml(c, overrides) for c in (args.config or DEFAULT_CONFIGS)]
    except ScenarioError as exc:
        print(f"simulate: {exc}", file=sys.stderr)
        return 2
    recs, labels, pms = [], [], []
    for sc in scenarios:
        rec, pm = run_with_phases(sc)
        recs.append(rec)
        labels.append(sc["scenario.name"])
        pms.append(pm)
    summary = write_report(recs, labels, pms, Path(args.output))
    for lab, m in summary.items():
        print(metrics_table(m, lab))
    print(f"simulate: report in {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
