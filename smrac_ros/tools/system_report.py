"""The report of any system's runs (``smrac_ros.systems``): its metrics per run and its error plot.

The aircraft's report (``smrac_ros.tools.report``) knows the maneuver's phases and the spacecraft's
(``smrac_ros.spacecraft.report``) its tracking phase; this one knows only what every system has,
its own error definition (``System.error``) in its own units.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, Sequence

from smrac_ros.systems import System, SystemRecord


def write_report(system: System, records: Sequence[SystemRecord], names: Sequence[str], out) -> Dict[str, dict]:
    """``summary.json``, ``metrics.md`` and ``error.png`` of ``records``; returns the summary."""
    out = Path(out)
    summary = {name: system.record_metrics(rec) for name, rec in zip(names, records)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "metrics.md").write_text(markdown(system, summary))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 4))
    for rec, name in zip(records, names):
        ax.plot(rec.t, rec.error, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{system.name} error [{system.error_unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "error.png", dpi=80)
    plt.close(fig)
    return summary


def markdown(system: System, summary: Dict[str, dict]) -> str:
    """One row per run: status, peak, RMS and final error, peak input, the B_hat error."""
    unit, u_unit = system.error_unit, system.units.get("input", "")
    lines = [f"| run | status | peak error [{unit}] | RMS [{unit}] | final (last 10 s) [{unit}] | "
             f"peak {system.input_name} [{u_unit}] | abs(B_hat - B_true) start -> end |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for name, m in summary.items():
        lines.append(f"| {name} | {m['status']} | {m['peak_error']:.4g} | {m['track_rms']:.4g} | {m['final_error']:.4g} | "
                     f"{m['peak_input']:.4g} | {m['B_error_initial']:.3g} -> {m['B_error_final']:.3g} |")
    return "\n".join(lines) + "\n"


def print_summary(system: System, summary: Dict[str, dict], tool: str, out) -> None:
    print(markdown(system, summary), end="")
    print(f"{tool}: report in {out} (summary.json, metrics.md, error.png)")


def write_any(system: System, records: Sequence[SystemRecord], names: Sequence[str], out) -> Dict[str, dict]:
    """The report of ``records``: the system's own (``System.write_report``), else ``write_report``."""
    if system.write_report is not None:
        return system.write_report(records, names, out)
    return write_report(system, records, names, out)


def print_any(system: System, summary: Dict[str, dict], tool: str, out) -> None:
    """The summary of ``write_any`` on stdout (``System.print_summary``, else ``print_summary``)."""
    if system.print_summary is not None:
        system.print_summary(summary, tool, out)
    else:
        print_summary(system, summary, tool, out)


def report_recordings(paths: Sequence, labels: Sequence[str], out):
    """Recordings of a system other than the aircraft (scenario from their metadata) -> (system, summary).

    Raises ``RecordingError`` (``smrac_ros.tools.mcap_run``) when they are not all of one system.
    """
    from smrac_ros.systems import system_of
    from smrac_ros.tools.mcap_run import RecordingError, recorded_scenario, system_record_from_mcap
    scenarios = [recorded_scenario(p) for p in paths]
    kinds = sorted({sc["system.module"] or sc["system.name"] for sc in scenarios})
    if len(kinds) > 1:
        raise RecordingError(f"the recordings are of several systems ({', '.join(kinds)}); report them one system at a time")
    system = system_of(scenarios[0])
    records = [system_record_from_mcap(p, sc) for p, sc in zip(paths, scenarios)]
    return system, write_any(system, records, labels, out)
