"""Sampled-data simulator: the definition of what the ROS stack must reproduce.

At t_k = k * dt_ns: the controller reads the plant state x_k and the reference sample r(t_k),
computes u_k (Eq. 17), advances its estimates by one Euler step with u_k, and the plant
integrates [t_k, t_k+1] with u_k held (after its rate and position limits).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.sim.build import RunObjects, build
from smrac_ros.scenario import Scenario


@dataclass
class RunRecord:
    """Per-step arrays of a run (index k is time t_k)."""

    t: np.ndarray
    x: np.ndarray            # (N, 8) plant state
    ref: np.ndarray          # (N, 14) reference sample vector (ReferenceSample.as_vector)
    u: np.ndarray            # (N, 3) surface command
    surfaces: np.ndarray     # (N, 3) applied surface positions over [t_k, t_k+1)
    A_hat: np.ndarray        # (N, 3, 10)
    B_hat: np.ndarray        # (N, 3, 3)
    diagnostics: np.ndarray  # (N, 10)
    A_true: np.ndarray
    B_true: np.ndarray
    meta: Dict[str, object] = field(default_factory=dict)


def run_sampled(sc: Scenario, objects: RunObjects = None) -> RunRecord:
    """Run the scenario at its control rate; returns the per-step record (steps + 1 samples)."""
    o = objects or build(sc)
    dt_ns = sc.dt_ns
    dt = dt_ns * 1e-9
    n = sc.steps
    rec: Dict[str, List] = {k: [] for k in ("t", "x", "ref", "u", "surfaces", "A_hat", "B_hat", "diagnostics")}
    for k in range(n + 1):
        t = k * dt_ns * 1e-9
        x = o.plant.x
        ref = o.maneuver.sample(t)
        u = o.controller.command(x, ref)
        rec["A_hat"].append(o.controller.smrac.A_hat)
        rec["B_hat"].append(o.controller.smrac.B_hat)
        o.controller.step_estimates(dt, u)
        rec["diagnostics"].append(o.controller.diagnostics())
        rec["t"].append(t)
        rec["x"].append(x)
        rec["ref"].append(ref.as_vector())
        rec["u"].append(u)
        if k < n:
            o.plant.step(u, dt)
        else:
            o.plant.actuate(u, dt)
        rec["surfaces"].append(o.plant.surfaces.copy())
    arrays = {k: np.array(v) for k, v in rec.items()}
    return RunRecord(**arrays, A_true=ac.a_matrix(o.truth), B_true=ac.b_matrix(o.truth),
                     meta={"scenario": sc["scenario.name"], "dt": dt})
