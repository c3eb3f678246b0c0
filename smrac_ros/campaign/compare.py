"""The comparison of laws on one campaign (``campaign --compare``): its cases, its table, its figures.

Every law flies the same members: the same draws (the member's scenario depends on the master
seed and its index alone, never on ``controller.law``), so the same airplanes, initial errors,
disturbances and, with ``sensors.seed`` dispersed, the same noise (common random numbers). The
driver (``smrac_ros.tools.campaign``) runs one sub-campaign per law and case into ``DIR/<law>/``;
this module turns their tables into ``comparison.json``, ``comparison.md`` and ``plots/``. No Dask.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from smrac_ros.aircraft.laws import LAWS
from smrac_ros.aircraft.model import SURFACE_LABELS
from smrac_ros.campaign.summary import finite_or_none, percentiles

FAULT_TIME_S = 6.0
# the fault cases: each surface at 50 % and 30 % at t = 6 s (in the turn), a stuck rudder, a damage draw
FAULT_CASES: Dict[str, dict] = {}
for _i, _surface in enumerate(SURFACE_LABELS):
    for _left in (0.5, 0.3):
        _eff = [1.0, 1.0, 1.0]
        _eff[_i] = _left
        FAULT_CASES[f"{_surface} at {int(_left * 100)} %"] = {"faults.effectiveness": _eff}
FAULT_CASES["rudder stuck"] = {"faults.stuck": "rudder"}
FAULT_CASES["damage, 30 % draw"] = {"faults.derivatives_fraction": 0.3}


def known_laws(base=None) -> tuple:
    """The laws a campaign's system flies: the aircraft's, the spacecraft's (with Basilisk's two), or
    a plug-in's (``smrac``, ``dynamic_inversion``)."""
    from smrac_ros.scenario import SPACECRAFT_LAWS
    from smrac_ros.systems import is_generic
    if base is None or not is_generic(base):
        return tuple(LAWS)
    return SPACECRAFT_LAWS if not base["system.module"] and base["system.name"] == "spacecraft" else (
        "smrac", "dynamic_inversion")


def parse_laws(text: str, base=None) -> List[str]:
    """``"smrac,indi"`` -> the laws, each known and named once (``ValueError`` naming the bad one).
    ``base``: the campaign's base scenario, whose system says which laws are known."""
    laws = [w.strip() for w in text.split(",") if w.strip()]
    known = known_laws(base)
    for law in laws:
        if law not in known:
            raise ValueError(f"--compare: unknown law {law!r} (known: {', '.join(known)})")
    if not laws or len(set(laws)) != len(laws):
        raise ValueError(f"--compare: a comma-separated list of distinct laws, got {text!r}")
    return laws


def _col(table, name) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in table.column(name).to_pylist()], dtype=float)


def law_row(table, margins: Optional[dict] = None, base=None) -> dict:
    """The comparison's numbers of one law from its members table (``base``: the campaign's base
    scenario; another system than the aircraft gets the percentiles of each of its metrics)."""
    n = table.num_rows
    in_control = int(n - _col(table, "departed").sum())
    row = {"members": n, "in_control": in_control, "passed": int(sum(table.column("passed").to_pylist()))}
    from smrac_ros.systems import is_generic, system_of
    if base is not None and is_generic(base):
        row.update({k: percentiles(_col(table, k)) for k in system_of(base).metric_keys})
        return row
    for key, name in (("peak", "all.attitude.peak"), ("turn_rms", "turn.attitude.rms"),
                      ("final", "last_2s.attitude.peak"), ("surface_rate_rms", "surface_rate_rms_dps"),
                      ("rate_limit_time", "rate_limit_time_s")):
        row[key] = percentiles(_col(table, name))
    b0, b1 = _col(table, "B_hat_error_initial"), _col(table, "B_hat_error_final")
    row["B_hat_error_smaller_at_end"] = float(np.mean(b1 < b0)) if n else math.nan
    for prefix, name in (("tdm", "input_delay_margin"), ("tlm", "sensor_latency_margin")):
        if f"{prefix}_bounded_s" in table.column_names:
            row[name] = percentiles(_col(table, f"{prefix}_bounded_s"))
    return row


def fault_row(table) -> dict:
    n = table.num_rows
    return {"members": n, "in_control": int(n - _col(table, "departed").sum()),
            "peak_after_fault": percentiles(_col(table, "after_fault.attitude.peak"))}


def _fmt(p: Optional[dict], keys=("p50", "p99", "max"), scale=1.0, digits=2) -> str:
    if not p or p.get("p50") is None:
        return "-"
    return " / ".join("-" if p.get(k) is None else f"{scale * p[k]:.{digits}f}" for k in keys)


def _system_markdown(result: dict) -> List[str]:
    """The laws' table of a system other than the aircraft: each of its metrics, median / 99th / worst."""
    keys = result["metric_keys"]
    lines = [f"# Comparison: {result['campaign']} ({result['system']}), {result['members']} members", "",
             "Same members under every law; median / 99th percentile / worst member.", "",
             "| law | in control | passed | " + " | ".join(keys) + " |", "|---|---:|---:|" + "---:|" * len(keys)]
    for law, r in result["laws"].items():
        lines.append(f"| {law} | {r['in_control']}/{r['members']} | {r['passed']} | "
                     + " | ".join(_fmt_g(r[k]) for k in keys) + " |")
    return lines


def _fmt_g(p: Optional[dict]) -> str:
    """median / 99th / worst in 3 significant digits (a system's metrics span decades)."""
    if not p or p.get("p50") is None:
        return "-"
    return " / ".join("-" if p.get(k) is None else f"{p[k]:.3g}" for k in ("p50", "p99", "max"))


def markdown(result: dict) -> str:
    """The comparison's tables (``comparison.md``)."""
    laws = result["laws"]
    if result.get("system", "aircraft") != "aircraft":
        return "\n".join(_system_markdown(result) + _resilience_lines(result)) + "\n"
    lines = [f"# Comparison: {result['campaign']}, {result['members']} members", "",
             "Same members, same noise draws under every law. Attitude errors in deg; median / 99th "
             "percentile / worst member.", "",
             "| law | in control | peak | turn RMS | final (last 2 s) | surface-rate RMS [deg/s] | "
             "time on a rate limit [s] | input-delay margin [ms], min / median | sensor-latency margin [ms], "
             "min / median | B_hat error smaller at the end |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for law, r in laws.items():
        lines.append(
            f"| {law} | {r['in_control']}/{r['members']} | {_fmt(r['peak'])} | {_fmt(r['turn_rms'])} | "
            f"{_fmt(r['final'], digits=3)} | {_fmt(r['surface_rate_rms'], digits=1)} | "
            f"{_fmt(r['rate_limit_time'], digits=2)} | "
            f"{_fmt(r.get('input_delay_margin'), ('min', 'p50'), 1e3, 0)} | "
            f"{_fmt(r.get('sensor_latency_margin'), ('min', 'p50'), 1e3, 0)} | "
            f"{100 * r['B_hat_error_smaller_at_end']:.0f} % |")
    lines += _resilience_lines(result)
    if result.get("faults"):
        lines += ["", f"Faults at t = {FAULT_TIME_S:g} s: in control; peak attitude error after the fault, "
                      f"median / 99th / worst [deg]", "",
                  "| fault | " + " | ".join(laws) + " |", "|---|" + "---:|" * len(laws)]
        for case, per_law in result["faults"].items():
            lines.append(f"| {case} | " + " | ".join(
                f"{r['in_control']}/{r['members']}; {_fmt(r['peak_after_fault'])}" for r in per_law.values()) + " |")
        for case, why in (result.get("faults_skipped") or {}).items():
            lines.append(f"| {case} | not flown: {why} |" + " |" * (len(laws) - 1))
    return "\n".join(lines) + "\n"


def _resilience_lines(result: dict) -> List[str]:
    if not result.get("resilience"):
        return []
    res = result["resilience"]
    lines = ["", f"Members in control / passing the criteria against {res['key']} ({res['runs']} members a point):", "",
             "| law | " + " | ".join(str(v) for v in res["values"]) + " |", "|---|" + "---:|" * len(res["values"])]
    for law, points in res["laws"].items():
        lines.append(f"| {law} | " + " | ".join(f"{p['in_control']} / {p['passed']}" for p in points) + " |")
    return lines


def write(root: Path, result: dict) -> List[Path]:
    """comparison.json and comparison.md in ``root``."""
    clean = finite_or_none(result)
    (root / "comparison.json").write_text(json.dumps(clean, indent=1, allow_nan=False))
    (root / "comparison.md").write_text(markdown(result))
    return [root / "comparison.json", root / "comparison.md"]


def plots(root: Path, tables: Dict[str, object], envelopes: Dict[str, Optional[np.ndarray]], trace_dt: float,
          resilience: Optional[dict], metric_keys: Sequence[str] = (), error_label: str = "") -> List[Path]:
    """Per-law distributions, envelopes of |attitude error| over time, and in-control against the sweep
    (``metric_keys``, ``error_label``: those of a system other than the aircraft)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    from smrac_ros.campaign.runner import ENVELOPE_EDGES
    out = root / "plots"
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    metrics = (("all.attitude.peak", "peak attitude error [deg]"), ("last_2s.attitude.peak", "final, last 2 s [deg]"),
               ("surface_rate_rms_dps", "surface-rate RMS [deg/s]"), ("turn.attitude.rms", "turn attitude RMS [deg]"))
    if metric_keys:                          # another system: its first four metrics
        metrics = tuple((k, k) for k in metric_keys[:4])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for ax, (name, label) in zip(axes.ravel(), metrics):
        values = {law: _col(t, name) for law, t in tables.items()}
        finite = np.concatenate([v[np.isfinite(v)] for v in values.values()]) if values else np.zeros(0)
        if finite.size and finite.max() > 0:
            lo = max(finite[finite > 0].min(), 1e-4) if (finite > 0).any() else 1e-4
            bins = np.geomspace(lo, finite.max() * 1.01, 40)
            for law, v in values.items():
                ax.hist(v[np.isfinite(v)], bins=bins, histtype="step", label=law, linewidth=1.5)
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("members")
    axes[0, 0].legend()
    fig.suptitle("per-law distributions (same members, same noise)")
    fig.tight_layout()
    paths.append(out / "compare_distributions.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4.5))
    centres = np.concatenate([[0.0], np.sqrt(ENVELOPE_EDGES[1:-1] * ENVELOPE_EDGES[2:])])
    for j, (law, env) in enumerate(envelopes.items()):
        if env is None:
            continue
        worst_axis = env.sum(axis=1)                       # (T, bins): the three axes' samples together
        cdf = np.cumsum(worst_axis, axis=1) / np.maximum(worst_axis.sum(axis=1, keepdims=True), 1)
        t = np.arange(env.shape[0]) * trace_dt
        for q, style in ((0.5, "-"), (0.99, "--")):
            idx = np.argmax(cdf >= q, axis=1)
            ax.plot(t, centres[idx], style, color=f"C{j}", label=f"{law} {'median' if q == 0.5 else '99 %'}")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(error_label or "|attitude error| per axis [deg]")
    ax.legend(ncol=2, fontsize=8)
    ax.set_title("envelopes")
    fig.tight_layout()
    paths.append(out / "compare_envelopes.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    if resilience:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for j, (law, points) in enumerate(resilience["laws"].items()):
            color = f"C{j}"
            ax.plot(resilience["values"], [100.0 * p["passed"] / p["members"] for p in points], "o-", color=color,
                    label=f"{law}: pass")
            ax.plot(resilience["values"], [100.0 * p["in_control"] / p["members"] for p in points], "s--",
                    color=color, alpha=0.6, label=f"{law}: in control")
        ax.set_xlabel(resilience["key"])
        ax.set_ylabel("members [%]")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        paths.append(out / "compare_resilience.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
