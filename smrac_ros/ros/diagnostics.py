"""Standard ROS diagnostics (``/diagnostics``, ``diagnostic_msgs/DiagnosticArray``) of our nodes.

Every node publishes one ``DiagnosticStatus`` at 1 Hz of wall time, named ``smrac_ros/<node>``,
with its own key-value pairs. The levels and their thresholds (the table in the manual's page on the controller in your own graph):

controller_node
    ERROR: inputs stale (timer mode: older than ``controller.max_input_age_s``), no input yet in
    timer mode, or sigma_min(B_hat) below ``SIGMA_MIN_ERROR`` of its initial value.
    WARN: an input saturated at the last step, a projection acting, or sigma_min(B_hat) below
    ``SIGMA_MIN_WARN`` of its initial value.
plant_node
    ERROR: a non-finite state. WARN: an input on a position limit (a plant with ``u_min``, ``u_max``),
    or the run held for a lagging recorder.
reference_node
    OK while it publishes.

Any node that has failed (watchdog, foreign traffic) reports ERROR with the reason.
"""

from __future__ import annotations

from typing import Dict, List, Tuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR = (int.from_bytes(v, "little") if isinstance(v, bytes) else int(v)
                   for v in (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR))
SIGMA_MIN_WARN = 0.2          # sigma_min(B_hat) / its initial value
SIGMA_MIN_ERROR = 0.02
PERIOD_S = 1.0                # wall-clock period of /diagnostics

Report = Tuple[int, str, Dict[str, object]]        # (level, message, values)


def worst(findings: List[Tuple[int, str]]) -> Tuple[int, str]:
    """The highest level among ``findings`` and the messages at that level ("OK" when none)."""
    if not findings:
        return OK, "OK"
    level = max(lvl for lvl, _ in findings)
    return level, "; ".join(msg for lvl, msg in findings if lvl == level)


def controller_report(system, ctrl, timer_mode: bool, input_age_s, max_input_age_s: float, steps: int,
                      sigma_min_initial: float, inputs: str = "") -> Report:
    """Level, message and values of the controller (``ctrl``: the law of a run of ``system``, with its
    ``estimates``; ``inputs``: the topics it reads, for the timer mode's messages)."""
    est = ctrl.estimates
    sigma_min = min_singular_value(est)
    findings = []
    if timer_mode and input_age_s is None:
        findings.append((ERROR, f"no input yet on {inputs}"))
    elif timer_mode and input_age_s > max_input_age_s:
        findings.append((ERROR, f"inputs stale: {input_age_s:.3f} s old > controller.max_input_age_s "
                                f"{max_input_age_s} s (estimates frozen, {system.input_name} held)"))
    if sigma_min < SIGMA_MIN_ERROR * sigma_min_initial:
        findings.append((ERROR, f"sigma_min(B_hat) {sigma_min:.3g} below {SIGMA_MIN_ERROR:g} of its initial value"))
    elif sigma_min < SIGMA_MIN_WARN * sigma_min_initial:
        findings.append((WARN, f"sigma_min(B_hat) {sigma_min:.3g} below {SIGMA_MIN_WARN:g} of its initial value"))
    saturated = [n for n, s in zip(system.input_labels, getattr(est, "saturated", np.zeros(0)).tolist()) if s]
    if saturated:
        findings.append((WARN, f"saturated: {', '.join(saturated)}"))
    projection = bool(getattr(est, "projection_active", False))
    if projection:
        findings.append((WARN, "projection acting on the estimates"))
    level, message = worst(findings)
    gains = getattr(est, "gains", None)
    values = {"system": system.name, "adaptation": getattr(gains, "adapt", False),
              "dead_zone_active": bool(getattr(est, "dead_zone_active", False)), "projection_active": projection,
              "sigma_min_B_hat": sigma_min, "saturated": ",".join(saturated) or "none",
              "input_age_s": "n/a" if input_age_s is None else input_age_s, "steps": steps}
    return level, message, values


def min_singular_value(estimates) -> float:
    """sigma_min(B_hat) of a law's estimates (their own, when they keep it)."""
    own = getattr(estimates, "min_singular_value_B_hat", None)
    return float(own()) if own is not None else float(np.linalg.svd(estimates.B_hat, compute_uv=False).min())


def plant_report(system, plant, x, sim_time_s: float, steps: int, held: bool) -> Report:
    """Level, message and values of the plant of a run of ``system`` (``x``: its sigma, omega now)."""
    findings = []
    applied = np.asarray(plant.applied, dtype=float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(np.asarray(plant.eta, dtype=float)))):
        findings.append((ERROR, "non-finite state"))
    lo, hi = getattr(plant, "u_min", None), getattr(plant, "u_max", None)
    at_limit = []
    if lo is not None and hi is not None:
        at_limit = [n for n, s, a, b in zip(system.input_labels, applied.tolist(), lo, hi) if s <= a or s >= b]
    if at_limit:
        findings.append((WARN, f"on a position limit: {', '.join(at_limit)}"))
    if held:
        findings.append((WARN, "held for the recorder"))
    level, message = worst(findings)
    unit = system.units.get("input", "")
    return level, message, {"system": system.name, "sim_time_s": sim_time_s, "steps": steps,
                            f"{system.input_name}_{unit}".replace(" ", "").replace("/", "_per_"):
                            ", ".join(f"{v:.4g}" for v in applied.tolist())}


def diagnostic_array(stamp, node_name: str, report: Report, failure=None) -> DiagnosticArray:
    """One ``DiagnosticArray`` with the node's status (ERROR with the reason if it has failed)."""
    level, message, values = report
    if failure:
        level, message = ERROR, f"failed: {failure}"
    status = DiagnosticStatus(level=bytes([level]), name=f"smrac_ros/{node_name}", message=message,
                              hardware_id="smrac_ros",
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg
