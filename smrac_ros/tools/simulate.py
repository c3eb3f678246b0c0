"""``simulate``: run scenarios in-process (sampled-data, no ROS) and write the report.

    simulate [--config FILE ...] [--output DIR] [-p key:=value ...]

Any system of the class: a shipped system's runs (``system.name``) get the system's own report, and a
user's own system (``system.module: package.module:factory``, ``smrac_ros.systems``) the generic
one. The runs of one call are of one system.
"""

from __future__ import annotations

import argparse
import sys

from smrac_ros.scenario import Scenario, ScenarioError, parse_overrides, shipped_config
from smrac_ros.systems import run_sampled, system_of
from smrac_ros.systems.report import show, write
from smrac_ros.tools.output import OutputError, prepare_output_dir
from smrac_ros.errors import exits_on_setup_error, fail

DEFAULT_CONFIGS = [shipped_config("paper_disturbed.yaml"), shipped_config("paper_no_adaptation.yaml")]


@exits_on_setup_error("simulate")
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="simulate", description=__doc__.splitlines()[0])
    ap.add_argument("--config", action="append", help="scenario YAML (repeat to overlay runs)")
    ap.add_argument("--params-file", dest="fragments", action="append", default=[], metavar="FRAGMENT",
                    help="a parameters file layered over every --config, key by key (e.g. a sensor preset)")
    ap.add_argument("--output", help="output directory (default: runs/simulate)")
    ap.add_argument("-p", dest="overrides", action="append", default=[], help="key:=value override")
    args = ap.parse_args(argv)
    try:
        overrides = parse_overrides(args.overrides)
        scenarios = [Scenario.from_files([c] + args.fragments, overrides) for c in (args.config or DEFAULT_CONFIGS)]
    except ScenarioError as exc:
        return fail("simulate", exc)
    systems = sorted({sc["system.module"] or sc["system.name"] for sc in scenarios})
    if len(systems) > 1:
        return fail("simulate", f"system.name: the runs of one call are of one system, got {', '.join(systems)}")
    try:
        out = prepare_output_dir(args.output or "runs/simulate", create_parents=args.output is None)
    except OutputError as exc:
        return fail("simulate", exc)
    try:
        system = system_of(scenarios[0])
        records = [run_sampled(sc) for sc in scenarios]
    except ScenarioError as exc:             # a cross-field check of the system's build, or its own code failing
        return fail("simulate", exc)
    summary = write(system, records, [sc["scenario.name"] for sc in scenarios], out)
    show(system, summary, "simulate", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
