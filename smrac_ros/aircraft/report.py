"""The airplane's report of runs: metrics per maneuver phase and the paper's figures (PNG).

Several runs are overlaid (e.g. with and without adaptation, the paper's Figs. 8-10). The
``report`` tool, ``run_all`` and ``simulate`` reach it through the aircraft's System
(``write_records``, ``print_summary``); ``metrics``, ``phases`` and ``errors_deg`` are the campaigns'.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np

PHASES = ("level_in", "roll_in", "turn", "roll_out", "level_out", "all")     # ``phases``, in table order
ERROR_LABELS = ("phi", "theta", "psi", "p", "q", "r", "alpha", "beta")
ERROR_UNITS = ("deg", "deg", "deg", "deg/s", "deg/s", "deg/s", "deg", "deg")


def errors_deg(rec) -> np.ndarray:
    """Plant minus reference [phi, theta, psi, p, q, r, alpha, beta] in deg and deg/s."""
    ref8 = np.concatenate([rec.ref[:, :6], rec.ref[:, 12:14]], axis=1)
    return np.degrees(rec.state - ref8)


def phases(t: np.ndarray, roll_in_start: float, roll_duration: float, roll_out_start: float) -> Dict[str, np.ndarray]:
    """Boolean masks of the maneuver phases."""
    a, b = roll_in_start, roll_in_start + roll_duration
    c, d = roll_out_start, roll_out_start + roll_duration
    return {"level_in": t < a, "roll_in": (t >= a) & (t < b), "turn": (t >= b) & (t < c),
            "roll_out": (t >= c) & (t < d), "level_out": t >= d, "all": np.ones_like(t, dtype=bool)}


def metrics(rec, phase_masks: Dict[str, np.ndarray], surface_min=None, surface_max=None) -> dict:
    """Peak, RMS and final errors per phase, control effort and rate, saturation time, estimates."""
    e = errors_deg(rec)
    dt = float(rec.t[1] - rec.t[0]) if rec.t.size > 1 else 0.0
    out: dict = {"status": rec.meta.get("status", "ok"), "errors": {}}
    if out["status"] == "diverged":
        out["departure_time_s"] = rec.meta["departure_time"]
    if out["status"] == "failed":
        out["failure"] = rec.meta["failure"]
    for name, m in phase_masks.items():
        if not m.any():
            continue
        out["errors"][name] = {
            lab: {"peak": float(np.abs(e[m, i]).max()), "rms": float(np.sqrt(np.mean(e[m, i] ** 2))),
                  "final": float(e[m, i][-1]), "unit": ERROR_UNITS[i]}
            for i, lab in enumerate(ERROR_LABELS)}
    u = np.degrees(rec.applied)
    names = ("aileron", "rudder", "elevator")
    out["controls"] = {n: {"rms_deg": float(np.sqrt(np.mean(u[:, i] ** 2))), "peak_deg": float(np.abs(u[:, i]).max()),
                           "rms_rate_dps": float(np.sqrt(np.mean((np.diff(u[:, i]) / dt) ** 2))) if dt else 0.0}
                       for i, n in enumerate(names)}
    sat = rec.diagnostics[:, 6:9] > 0.5
    out["saturation_time_s"] = {n: float(sat[:, i].sum() * dt) for i, n in enumerate(names)}
    out["estimates"] = {
        "A_hat_error_fro_initial": float(np.linalg.norm(rec.A_hat[0] - rec.A_true)),
        "A_hat_error_fro_final": float(np.linalg.norm(rec.A_hat[-1] - rec.A_true)),
        "B_hat_error_fro_initial": float(np.linalg.norm(rec.B_hat[0] - rec.B_true)),
        "B_hat_error_fro_final": float(np.linalg.norm(rec.B_hat[-1] - rec.B_true)),
        "sigma_min_B_hat_min": float(rec.diagnostics[:, 9].min()),
        "dead_zone_time_s": float((rec.diagnostics[:, 4] > 0.5).sum() * dt),
        "projection_time_s": float((rec.diagnostics[:, 5] > 0.5).sum() * dt),
    }
    return out


def metrics_table(m: dict, name: str = "") -> str:
    """A Markdown table: peak / RMS / final per error, whole run, plus the per-phase peaks of angles."""
    lines = [f"### {name}" if name else "", ""]
    if m.get("status") == "diverged":
        lines += [f"**DIVERGED**: control lost at t = {m['departure_time_s']:.2f} s (an attitude error beyond "
                  f"scenario.departure_deg); the figures below are up to then.", ""]
    if m.get("status") == "failed":
        lines += [f"**PLANT FAILED**: {m['failure']}; the figures below are up to then.", ""]
    lines += ["| error | unit | peak | RMS | final |", "|---|---|---:|---:|---:|"]
    for lab, v in m["errors"]["all"].items():
        lines.append(f"| {lab} | {v['unit']} | {v['peak']:.3f} | {v['rms']:.3f} | {v['final']:.3f} |")
    lines += ["", "| phase | peak phi | peak theta | peak psi | peak beta |", "|---|---:|---:|---:|---:|"]
    for ph, v in m["errors"].items():
        if ph != "all":
            lines.append(f"| {ph} | {v['phi']['peak']:.3f} | {v['theta']['peak']:.3f} | {v['psi']['peak']:.3f} | {v['beta']['peak']:.3f} |")
    c, s, est = m["controls"], m["saturation_time_s"], m["estimates"]
    lines += ["", "| surface | peak deg | RMS deg | RMS rate deg/s | saturated s |", "|---|---:|---:|---:|---:|"]
    for n in c:
        lines.append(f"| {n} | {c[n]['peak_deg']:.2f} | {c[n]['rms_deg']:.2f} | {c[n]['rms_rate_dps']:.2f} | {s[n]:.2f} |")
    lines += ["", f"||A_hat-A||_F {est['A_hat_error_fro_initial']:.2f} -> {est['A_hat_error_fro_final']:.2f}; "
                  f"||B_hat-B||_F {est['B_hat_error_fro_initial']:.2f} -> {est['B_hat_error_fro_final']:.2f}; "
                  f"min sigma_min(B_hat) {est['sigma_min_B_hat_min']:.3f}; dead zone {est['dead_zone_time_s']:.2f} s; "
                  f"projection {est['projection_time_s']:.2f} s", ""]
    return "\n".join(lines)


def figures(recs: Sequence, labels: Sequence[str], outdir: Path) -> List[Path]:
    """The paper's figures as PNG: Fig. 1 reference, error figures (2/3, 5/6, 8/9), controls (4, 7, 10).

    Several records are overlaid (e.g. with and without adaptation, Figs. 8-10).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    r0 = recs[0]
    D = np.degrees
    fig, axes = plt.subplots(4, 2, figsize=(11, 10), sharex=True)
    ref_series = [("phi_r [deg]", D(r0.ref[:, 0])), ("theta_r [deg]", D(r0.ref[:, 1])), ("psi_r [deg]", D(r0.ref[:, 2])),
                  ("p_r, q_r, r_r [deg/s]", D(r0.ref[:, 3:6])), ("alpha_r [deg]", D(r0.ref[:, 12])),
                  ("beta_r [deg]", D(r0.ref[:, 13])), ("u_r [deg]", D(r0.ref[:, 9:12])),
                  ("omega_r_dot [deg/s^2]", D(r0.ref[:, 6:9]))]
    for ax, (lab, val) in zip(axes.ravel(), ref_series):
        ax.plot(r0.t, val)
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[3, 0].legend(["aileron", "rudder", "elevator"], fontsize=8)
    paths.append(save_figure(fig, axes[-1], "Fig. 1: open-loop reference trajectory (9-g, 180-deg level turn)",
                             outdir / "fig1_reference.png", 90))

    groups = [("errors_pqr_alpha", [3, 4, 5, 6], "Errors P, Q, R, alpha"),
              ("errors_beta_phi_theta_psi", [7, 0, 1, 2], "Errors beta, phi, theta, psi")]
    for fname, idx, title in groups:
        fig, axes = plt.subplots(len(idx), 1, figsize=(9, 9), sharex=True)
        for rec, lab in zip(recs, labels):
            e = errors_deg(rec)
            for ax, i in zip(axes, idx):
                ax.plot(rec.t, e[:, i], label=lab)
                ax.set_ylabel(f"{ERROR_LABELS[i]} [{ERROR_UNITS[i]}]")
                ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        paths.append(save_figure(fig, axes[-1:], f"{title} vs time ({', '.join(labels)})", outdir / f"{fname}.png", 90))

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for rec, lab in zip(recs, labels):
        for ax, i, n in zip(axes, (2, 0, 1), ("elevator", "aileron", "rudder")):
            ax.plot(rec.t, D(rec.applied[:, i]), label=lab)
            ax.set_ylabel(f"{n} [deg]")
            ax.grid(True, alpha=0.3)
    for ax, i in zip(axes, (2, 0, 1)):
        ax.plot(r0.t, D(r0.ref[:, 9 + i]), "k--", lw=0.8, label="reference u_r")
    axes[0].legend(fontsize=8)
    paths.append(save_figure(fig, axes[-1:], "Controls (delta_e, delta_a, delta_r) vs time", outdir / "controls.png",
                             90))
    return paths


def save_figure(fig, bottom, title: str, path: Path, dpi: int) -> Path:
    """Label the time axes of ``bottom``, title ``fig``, then lay it out, write it to ``path`` and close it
    (``campaign.summary.save_png``).

    Parameters
    ----------
    fig, bottom : Figure, sequence of Axes
        The figure and its bottom row (whose x axes are time [s]).
    title, path, dpi : str, Path, int
        Its title, the PNG file written and its resolution.

    Returns
    -------
    Path
        ``path``.
    """
    from smrac_ros.campaign.summary import save_png
    for ax in bottom:
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    return save_png(fig, path, dpi)


def write_report(recs: Sequence, labels: Sequence[str], phase_masks_list, outdir: Path) -> dict:
    """Figures, ``metrics.md`` and ``summary.json`` in ``outdir``; returns the summary.

    Each record ends at its departure, if it has one: the loop's do, and ``smrac_ros.systems.report.write``
    cuts a recording's there (``within_control``) before a system's report sees it, so no metric or
    figure sees a diverged part.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    summary = {lab: metrics(rec, pm) for rec, lab, pm in zip(recs, labels, phase_masks_list)}
    (outdir / "summary.json").write_text(json.dumps(summary, indent=2))
    (outdir / "metrics.md").write_text("\n".join(metrics_table(m, lab) for lab, m in summary.items()))
    figures(recs, labels, outdir)
    return summary


def write_records(recs: Sequence, labels: Sequence[str], outdir: Path) -> dict:
    """``write_report`` of records whose ``meta`` holds the maneuver's phases (``roll_in_start``,
    ``roll_duration``, ``roll_out_start``: what the aircraft's runs record)."""
    masks = [phases(r.t, r.meta["roll_in_start"], r.meta["roll_duration"], r.meta["roll_out_start"]) for r in recs]
    return write_report(recs, labels, masks, outdir)


def print_summary(summary: dict, tool: str, out) -> None:
    """The metrics tables of a report on stdout, then where the files are."""
    for lab, m in summary.items():
        print(metrics_table(m, lab))
    print(f"{tool}: report in {out} (summary.json, metrics.md, *.png)")

