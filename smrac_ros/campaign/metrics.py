"""A member's metrics as one flat row: the columns of a campaign's Parquet file and its criteria.

The columns are its system's (``System.metric_names``): ``departed`` (0/1), ``departure_time_s``
(NaN when in control) and the system's ``metric_keys`` (its own, e.g. per phase of its reference:
a shipped system's from its package, a plug-in's from its ``System.metrics``). A metric a departed
member never reached is NaN (a criterion on NaN fails).
"""

from __future__ import annotations

import math
from typing import Dict, List


def metric_names(base) -> List[str]:
    """Every metric column of a campaign on ``base`` (a Scenario), in table order."""
    from smrac_ros.systems import system_of
    return list(system_of(base).metric_names())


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
    """The row of one run of a system without its own batch (``System.record_metrics``): ``departed``,
    ``departure_time_s`` (the step it passed ``System.departure``; NaN in control) and its metrics."""
    m = system.record_metrics(rec)
    departed = m["status"] != "ok"
    row = {"departed": float(departed),
           "departure_time_s": float(rec.t[-1] + rec.meta["dt"]) if departed and len(rec.t) else math.nan}
    row.update({k: float(m[k]) for k in system.metric_keys})
    return row
