"""The spacecraft's report: its metrics per run (``summary.json``, ``metrics.md``) and two figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np

from smrac_ros import systems
from smrac_ros.systems import RunRecord

FINAL_WINDOW_S = 10.0          # "final error": the largest error over the last 10 s
METRIC_KEYS = ("peak_error_deg", "track_rms_deg", "final_error_deg", "peak_torque_nm", "B_error_initial",
               "B_error_final", "peak_after_fault_deg")


def write_report(records: Sequence[RunRecord], names: Sequence[str], out) -> Dict[str, dict]:
    """``summary.json`` and ``metrics.md`` with ``metrics`` of each run, and ``attitude_error.png``
    (the principal angle of B relative to R) and ``torque.png`` (the commands). Returns the summary."""
    out = Path(out)
    summary = {name: metrics(rec) for name, rec in zip(names, records)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "metrics.md").write_text(metrics_markdown(summary))
    _figures(records, names, out)
    return summary


def metrics_markdown(summary: Dict[str, dict]) -> str:
    """One row per run: status, peak, tracking RMS and final attitude error, peak torque, B_hat error."""
    lines = ["| run | status | peak error [deg] | tracking RMS [deg] | final (last 10 s) [deg] | peak torque [N m] | "
             "abs(B_hat - B_true) start -> end |", "|---|---|---:|---:|---:|---:|---:|"]
    for name, m in summary.items():
        lines.append(f"| {name} | {m['status']} | {m['peak_error_deg']:.3f} | {m['track_rms_deg']:.5f} | "
                     f"{m['final_error_deg']:.5f} | {m['peak_torque_nm']:.3f} | "
                     f"{m['B_error_initial']:.2e} -> {m['B_error_final']:.2e} |")
    return "\n".join(lines) + "\n"


def print_summary(summary: Dict[str, dict], tool: str, out) -> None:
    """The metrics table on stdout, then where the files are."""
    print(metrics_markdown(summary), end="")
    print(f"{tool}: report in {out} (summary.json, metrics.md, attitude_error.png, torque.png)")


def _figures(records: List[RunRecord], names: Sequence[str], out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 4))
    for rec, name in zip(records, names):
        ax.semilogy(rec.t, np.maximum(rec.error, 1e-6), label=name)
    ax.axvline(records[0].meta["track_start"], color="k", lw=0.8, ls=":", label="tracking starts")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("attitude error [deg]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "attitude_error.png", dpi=80)
    plt.close(fig)
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for rec, name in zip(records, names):
        for j, ax in enumerate(axes):
            ax.plot(rec.t, rec.u[:, j], label=name)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"u_{j + 1} [N m]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "torque.png", dpi=80)
    plt.close(fig)


def metrics(rec: RunRecord) -> Dict[str, float]:
    """The numbers the spacecraft's targets judge, in degrees and N m: the tracking phase's RMS attitude error, the
    final error (the largest over the last ``FINAL_WINDOW_S``), the peak error, the peak torque
    command, ``norm(B_hat - B_true)`` (Frobenius) at the start and the end, and the peak error from an
    in-flight fault on (NaN without one; ``smrac_ros.systems.metrics``)."""
    m = systems.metrics(rec, rec.meta["track_start"], FINAL_WINDOW_S)
    return {"status": m["status"], "peak_error_deg": m["peak_error"], "track_rms_deg": m["track_rms"],
            "final_error_deg": m["final_error"], "peak_torque_nm": m["peak_input"],
            "B_error_initial": m["B_error_initial"], "B_error_final": m["B_error_final"],
            "peak_after_fault_deg": m["peak_after_fault"]}
