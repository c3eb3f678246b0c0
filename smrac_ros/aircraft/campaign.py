"""The airplane's campaigns: its metrics as one flat row per member, its members batched, its comparison table.

Column names are ``{phase}.{quantity}.{stat}``:

- phase: level_in, roll_in, turn, roll_out, level_out, all (``report.phases``);
- quantity: attitude, rate, air_data (the largest ``|error|`` of phi/theta/psi, p/q/r, alpha/beta), and,
  for the phase ``all`` only, each of phi, theta, psi, p, q, r, alpha, beta;
- stat: peak (``max |error|``), rms, final (``|error|`` at the phase's last step);
  deg for attitudes and air data, deg/s for rates.

and the run-wide ``departed`` (0/1), ``departure_time_s`` (NaN when in control),
``saturation_time_s.{aileron,rudder,elevator}``, ``sigma_min_B_hat_min``, ``A_hat_norm_max``,
``B_hat_norm_max`` (Frobenius) and ``dead_zone_time_s``; the surfaces' work,
``surface_rate_rms_dps[.{surface}]`` and ``rate_limit_time_s[.{surface}]`` (the largest of the three
without a surface; on a rate limit: at 99 % of ``actuators.rate_dps`` or more);
``after_fault.attitude.peak`` (the largest attitude error from ``faults.time_s`` on, deg),
``last_2s.attitude.peak`` (the largest over the run's last 2 s, deg; NaN for a member that departed) and
``B_hat_error_initial`` / ``B_hat_error_final`` (``|B_hat - B_true|_F`` at the first and last step).
A phase a departed member never reached is NaN (a criterion on NaN fails).


The aircraft's ``System`` (``smrac_ros.aircraft.system``) hands these to the campaign tools:
``METRIC_KEYS`` (its columns), ``run_members`` (its batch, ``smrac_ros.aircraft.batched``),
``COMPARE_COLUMNS`` and ``compare_markdown`` (its row and table in a comparison of laws),
``FAULT_CASES`` and ``SUMMARY_METRICS``.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence


from smrac_ros.aircraft.model import SURFACE_LABELS
from smrac_ros.aircraft.report import PHASES

GROUPS = {"attitude": ("phi", "theta", "psi"), "rate": ("p", "q", "r"), "air_data": ("alpha", "beta")}
STATS = ("peak", "rms", "final")
SURFACES = SURFACE_LABELS
RUN_WIDE = (("departed", "departure_time_s", "sigma_min_B_hat_min", "A_hat_norm_max", "B_hat_norm_max",
             "dead_zone_time_s") + tuple(f"saturation_time_s.{s}" for s in SURFACES)
            + ("surface_rate_rms_dps",) + tuple(f"surface_rate_rms_dps.{s}" for s in SURFACES)
            + ("rate_limit_time_s",) + tuple(f"rate_limit_time_s.{s}" for s in SURFACES)
            + ("after_fault.attitude.peak", "last_2s.attitude.peak", "B_hat_error_initial", "B_hat_error_final"))



# every metric column but departed and departure_time_s (the class's), in table order
METRIC_KEYS = (tuple(f"{ph}.{g}.{st}" for ph in PHASES for g in GROUPS for st in STATS)
               + tuple(f"all.{lab}.{st}" for labs in GROUPS.values() for lab in labs for st in STATS) + RUN_WIDE[2:])
# a comparison's row: (row key, metric)
COMPARE_COLUMNS = (("peak", "all.attitude.peak"), ("turn_rms", "turn.attitude.rms"), ("final", "last_2s.attitude.peak"),
                   ("surface_rate_rms", "surface_rate_rms_dps"), ("rate_limit_time", "rate_limit_time_s"))
COMPARE_PLOTS = (("all.attitude.peak", "peak attitude error [deg]"), ("last_2s.attitude.peak", "final, last 2 s [deg]"),
                 ("surface_rate_rms_dps", "surface-rate RMS [deg/s]"), ("turn.attitude.rms", "turn attitude RMS [deg]"))
SUMMARY_METRICS = ("all.attitude.peak", "all.rate.peak", "all.air_data.peak", "all.attitude.rms", "level_out.attitude.final",
                   "sigma_min_B_hat_min", "B_hat_norm_max", "A_hat_norm_max", "saturation_time_s.elevator")


def flat_metrics(m: dict) -> Dict[str, float]:
    """The row of one ``run_batched(keep="metrics")`` / ``record_metrics`` result."""
    row: Dict[str, float] = {}
    errors = m["errors"]
    for ph in PHASES:
        e = errors.get(ph)
        for g, labs in GROUPS.items():
            for st in STATS:
                row[f"{ph}.{g}.{st}"] = max(abs(e[lab][st]) for lab in labs) if e else math.nan
    for labs in GROUPS.values():
        for lab in labs:
            for st in STATS:
                row[f"all.{lab}.{st}"] = abs(errors["all"][lab][st]) if "all" in errors else math.nan
    row["departed"] = float(m["status"] != "ok")
    row["departure_time_s"] = float(m.get("departure_time_s", math.nan))
    row["sigma_min_B_hat_min"] = m["sigma_min_B_hat_min"]
    row["A_hat_norm_max"] = m["A_hat_norm_max"]
    row["B_hat_norm_max"] = m["B_hat_norm_max"]
    row["dead_zone_time_s"] = m["dead_zone_time_s"]
    for s in SURFACES:
        row[f"saturation_time_s.{s}"] = m["saturation_time_s"][s]
    for key in ("surface_rate_rms_dps", "rate_limit_time_s"):
        for s in SURFACES:
            row[f"{key}.{s}"] = m[key][s]
        row[key] = max(m[key][s] for s in SURFACES)
    row["after_fault.attitude.peak"] = m["after_fault_attitude_peak_deg"]
    row["last_2s.attitude.peak"] = m["last_attitude_peak_deg"]
    row["B_hat_error_initial"], row["B_hat_error_final"] = m["B_hat_error_fro"]
    return row


def run_members(scenarios: Sequence, engine: str = "batched") -> List[dict]:
    """The members' rows, statuses and attitude-error traces (phi, theta, psi), batched
    (``run_batched``) or with ``engine`` "sampled" one by one through ``run_sampled``."""
    from smrac_ros.aircraft.batched import run_batched, sampled_member
    results = run_batched(scenarios, keep="metrics") if engine == "batched" else [
        sampled_member(sc, "metrics") for sc in scenarios]
    return [{"row": flat_metrics(r), "status": r["status"], "trace": r["attitude_trace_deg"]} for r in results]


# the fault cases: each surface at 50 % and 30 % at t = 6 s (in the turn), a stuck rudder, a damage draw
FAULT_CASES: Dict[str, dict] = {}
for _i, _surface in enumerate(SURFACE_LABELS):
    for _left in (0.5, 0.3):
        _eff = [1.0, 1.0, 1.0]
        _eff[_i] = _left
        FAULT_CASES[f"{_surface} at {int(_left * 100)} %"] = {"faults.effectiveness": _eff}
FAULT_CASES["rudder stuck"] = {"faults.stuck": "rudder"}
FAULT_CASES["damage, 30 % draw"] = {"faults.derivatives_fraction": 0.3}


def _fmt(p: Optional[dict], keys=("p50", "p99", "max"), scale=1.0, digits=2) -> str:
    if not p or p.get("p50") is None:
        return "-"
    return " / ".join("-" if p.get(k) is None else f"{scale * p[k]:.{digits}f}" for k in keys)


def compare_markdown(result: dict, resilience_lines, fault_time_s: float) -> list:
    """The comparison's tables (``comparison.md``): attitude errors, the surfaces' work, both margins, the
    learned B, the sweep (``resilience_lines``) and the fault cases."""
    laws = result["laws"]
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
    from smrac_ros.campaign.compare import frozen_margin_lines, gain_margin_lines, margins_note
    lines += margins_note(result)
    lines += gain_margin_lines(result, SURFACE_LABELS)
    lines += frozen_margin_lines(result, SURFACE_LABELS)
    lines += resilience_lines
    if result.get("faults"):
        lines += ["", f"Faults at t = {fault_time_s:g} s: in control; peak attitude error after the fault, "
                      f"median / 99th / worst [deg]", "",
                  "| fault | " + " | ".join(laws) + " |", "|---|" + "---:|" * len(laws)]
        for case, per_law in result["faults"].items():
            lines.append(f"| {case} | " + " | ".join(
                f"{r['in_control']}/{r['members']}; {_fmt(r['peak_after_fault'])}" for r in per_law.values()) + " |")
        for case, why in (result.get("faults_skipped") or {}).items():
            lines.append(f"| {case} | not flown: {why} |" + " |" * (len(laws) - 1))
    return lines
