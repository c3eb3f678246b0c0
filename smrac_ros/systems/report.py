"""The report of any system's runs: the system's own (``System.write_report``, ``System.print_summary``),
else the class's, its metrics per run and its error plot (``write``, ``show``).

A system's own report knows what is its own (e.g. the phases of its reference); the class's knows
only what every system has, its own error definition (``System.error``) in its own units.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, Sequence

from smrac_ros.systems.system import RunRecord, System


def write_report(system: System, records: Sequence[RunRecord], names: Sequence[str], out) -> Dict[str, dict]:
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


def write(system: System, records: Sequence[RunRecord], names: Sequence[str], out) -> Dict[str, dict]:
    """The report of ``records``, each up to its departure (``within_control``: no metric or figure
    sees a diverged part): the system's own (``System.write_report``), else ``write_report``."""
    from smrac_ros.systems.loop import within_control
    records = [within_control(r, system.departure) for r in records]
    if system.write_report is not None:
        return system.write_report(records, names, out)
    return write_report(system, records, names, out)


def show(system: System, summary: Dict[str, dict], tool: str, out) -> None:
    """The summary of ``write`` on stdout (``System.print_summary``, else ``print_summary``)."""
    if system.print_summary is not None:
        system.print_summary(summary, tool, out)
    else:
        print_summary(system, summary, tool, out)
