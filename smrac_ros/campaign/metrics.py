"""A member's metrics as one flat row: the columns of a campaign's Parquet file and its criteria.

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
"""

from __future__ import annotations

import math
from typing import Dict, List

from smrac_ros.aircraft.batched import PHASES

GROUPS = {"attitude": ("phi", "theta", "psi"), "rate": ("p", "q", "r"), "air_data": ("alpha", "beta")}
STATS = ("peak", "rms", "final")
SURFACES = ("aileron", "rudder", "elevator")
RUN_WIDE = (("departed", "departure_time_s", "sigma_min_B_hat_min", "A_hat_norm_max", "B_hat_norm_max",
             "dead_zone_time_s") + tuple(f"saturation_time_s.{s}" for s in SURFACES)
            + ("surface_rate_rms_dps",) + tuple(f"surface_rate_rms_dps.{s}" for s in SURFACES)
            + ("rate_limit_time_s",) + tuple(f"rate_limit_time_s.{s}" for s in SURFACES)
            + ("after_fault.attitude.peak", "last_2s.attitude.peak", "B_hat_error_initial", "B_hat_error_final"))


def metric_names(base=None) -> List[str]:
    """Every metric column, in table order: the aircraft's, or with ``base`` (a Scenario) of another
    system (``smrac_ros.systems``), ``departed``, ``departure_time_s`` and its ``System.metric_keys``."""
    from smrac_ros.systems import is_generic, system_of
    if base is not None and is_generic(base):
        return ["departed", "departure_time_s"] + list(system_of(base).metric_keys)
    names = [f"{ph}.{g}.{st}" for ph in PHASES for g in GROUPS for st in STATS]
    names += [f"all.{lab}.{st}" for labs in GROUPS.values() for lab in labs for st in STATS]
    return names + list(RUN_WIDE)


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


def passes(row: Dict[str, float], criteria) -> bool:
    """Every criterion holds on the row."""
    return all(c.passes(row[c.metric]) for c in criteria)


def severity(row: Dict[str, float], rank_by: str) -> float:
    """What ranks the worst members: a departure first (earliest worst), then ``rank_by``, largest first."""
    if row["departed"]:
        return math.inf if math.isnan(row["departure_time_s"]) else 1e12 - row["departure_time_s"]
    v = row[rank_by]
    return -math.inf if math.isnan(v) else v


def system_row(system, rec) -> Dict[str, float]:
    """The row of one run of a system other than the aircraft (``System.record_metrics``): ``departed``,
    ``departure_time_s`` (the step it passed ``System.departure``; NaN in control) and its metrics."""
    m = system.record_metrics(rec)
    departed = m["status"] != "ok"
    row = {"departed": float(departed),
           "departure_time_s": float(rec.t[-1] + rec.meta["dt"]) if departed and len(rec.t) else math.nan}
    row.update({k: float(m[k]) for k in system.metric_keys})
    return row
