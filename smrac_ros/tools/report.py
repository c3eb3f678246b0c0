"""report: metrics and figures (PNG) from recordings, offline (no ROS spinning).

    report RUN.mcap [RUN2.mcap ...] [--label NAME ...] [--output DIR]

Several runs of one system are overlaid (e.g. with and without adaptation, the paper's Figs. 8-10).
The scenario of each run is read from the recording itself, so the estimates' distance from the
true parameters and the system's own phases are exact. The report is the system's
(``smrac_ros.systems.report``: a system's own, e.g. per phase of its reference with its own figures,
else the class's error plot); ``run_all`` writes the same one after a run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from smrac_ros.errors import exits_on_setup_error, fail


def report_recordings(paths: Sequence, labels: Sequence[str], out):
    """Recordings of one system (scenario from their metadata) -> (system, summary), the report in ``out``.

    Raises ``RecordingError`` (``smrac_ros.tools.mcap_run``) when they are not all of one system.
    """
    from smrac_ros.systems import system_of
    from smrac_ros.systems.report import write
    from smrac_ros.tools.mcap_run import RecordingError, record_from_mcap, recorded_scenario
    scenarios = [recorded_scenario(p) for p in paths]
    kinds = sorted({sc["system.module"] or sc["system.name"] for sc in scenarios})
    if len(kinds) > 1:
        raise RecordingError(f"the recordings are of several systems ({', '.join(kinds)}); report them one system at a time")
    system = system_of(scenarios[0])
    records = [record_from_mcap(p, sc) for p, sc in zip(paths, scenarios)]
    return system, write(system, records, labels, out)


@exits_on_setup_error("report")
def main(argv=None) -> int:
    from smrac_ros.scenario import ScenarioError
    from smrac_ros.systems.report import show
    from smrac_ros.tools.mcap_run import RecordingError, check_recording, recorded_scenario
    from smrac_ros.tools.output import OutputError, prepare_output_dir

    ap = argparse.ArgumentParser(prog="report", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="MCAP recordings (two or more are overlaid)")
    ap.add_argument("--label", action="append", help="legend label per run (default: scenario name)")
    ap.add_argument("--output", help="output directory (default: report/ beside the first run)")
    args = ap.parse_args(argv)
    if args.label and len(args.label) != len(args.runs):
        return fail("report", f"--label given {len(args.label)} times for {len(args.runs)} runs")
    try:
        scenarios = []
        for p in args.runs:
            check_recording(p)
            scenarios.append(recorded_scenario(p))
        labels = [sc["scenario.name"] for sc in scenarios]
        labels = args.label or [lab if labels.count(lab) == 1 else f"{lab} ({Path(p).parent.name})"
                                for lab, p in zip(labels, args.runs)]
        out = prepare_output_dir(args.output or Path(args.runs[0]).parent / "report", create_parents=False)
        system, summary = report_recordings(args.runs, labels, out)
    except (RecordingError, OutputError, ScenarioError) as exc:
        return fail("report", exc)
    show(system, summary, "report", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
