"""Continuous-time simulator: the controller inside the ODE right-hand side (the theory's setting).

Tracks the continuous design reference (``Maneuver``). Surface position limits are applied; rate limits need actuator states and are not modelled here.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.sim.build import build


def run_continuous(sc: Scenario, t_eval=None, rtol: float = 1e-9, atol: float = 1e-11):
    """Integrate [x (8), A_hat (30), B_hat (9)] over the scenario; returns the solve_ivp solution."""
    o = build(sc)
    ctrl = o.controller
    smrac = ctrl.smrac
    truth, d = o.truth, o.plant.d

    def rhs(t, z):
        x = z[:8]
        smrac.A_hat = z[8:38].reshape(3, 10)
        smrac.B_hat = z[38:47].reshape(3, 3)
        u = ctrl.command(x, o.maneuver.design.sample(t))
        if smrac.gains.adapt:
            A_dot, B_dot = smrac._rates(smrac.last.J, smrac.last.y, smrac.last.g, u)
        else:
            A_dot, B_dot = np.zeros((3, 10)), np.zeros((3, 3))
        return np.concatenate([ac.state_derivative(truth, x, u, d), A_dot.ravel(), B_dot.ravel()])

    z0 = np.concatenate([o.plant.x, smrac.A_hat.ravel(), smrac.B_hat.ravel()])
    sol = solve_ivp(rhs, (0.0, sc["scenario.duration"]), z0, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
    if not sol.success:
        raise RuntimeError(f"continuous simulation failed: {sol.message}")
    return sol, o
