"""Continuous-time simulator: the controller inside the ODE right-hand side (the theory's setting).

Tracks the continuous design reference (``Maneuver``). Surface position limits are applied. With
``actuators.bandwidth_rad_s`` > 0 the three actuator positions are states of the ODE,
delta' = clip(w (clamp(u) - delta), -rate, rate) (the sampled plant's model, ``actuator.py``); the
hedged law then also carries its hedge state e_h. Without a lag, rate limits need actuator states
and are not modelled. A transport delay (``actuators.delay_steps``) and the discrete low-pass
filter of the adaptive part are sampled-data constructs: they are refused here, naming the key.
A run that loses control (an attitude error beyond ``scenario.departure_deg``) stops there, with
``sol.status_text`` "diverged" (else "ok"), as the sampled simulator does.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.sim.build import build


def run_continuous(sc: Scenario, t_eval=None, rtol: float = 1e-9, atol: float = 1e-11):
    """Integrate [x (8), A_hat (30), B_hat (9)] (+ delta (3) and e_h (3) with a lagged actuator).

    Returns the solve_ivp solution and the run objects.
    """
    for key in ("actuators.delay_steps", "controller.filter_bandwidth_rad_s"):
        if sc[key]:
            raise ScenarioError(f"{key}: {sc[key]} is a sampled-data construct the continuous simulator does not "
                                f"model; use run_sampled (simulate) or set it to 0")
    o = build(sc)
    ctrl = o.controller
    smrac = ctrl.smrac
    truth, d = o.truth, o.plant.d
    act = o.plant.actuator
    lagged = act.lagged
    hedge = smrac.gains.hedge
    if hedge and not lagged:
        raise ScenarioError("controller.hedge: the continuous simulator hedges only a lagged actuator "
                            "(actuators.bandwidth_rad_s > 0); with an instantaneous one the surfaces are the command")
    rate = np.array(act.rate)
    lo, hi = np.array(act.lo), np.array(act.hi)

    def rhs(t, z):
        x = z[:8]
        smrac.A_hat = z[8:38].reshape(3, 10)
        smrac.B_hat = z[38:47].reshape(3, 3)
        u = ctrl.command(x, o.maneuver.design.sample(t))
        if not lagged:
            delta, tail = u, []
        else:
            delta = z[47:50]
            delta_dot = np.clip(act.bandwidth * (np.clip(u, lo, hi) - delta), -rate, rate)
            tail = [delta_dot]
        last = smrac.last
        if hedge:
            e_h = z[50:53]
            A_dot, B_dot = smrac._rates(last.J, last.y - e_h, last.g, delta)
            # e_h' = A_m e_h + J B_hat (delta - u) (SmracController: hedge)
            tail.append(smrac._Am.dot(e_h) + last.J.dot(smrac.B_hat.dot(delta - u)))
        elif smrac.gains.adapt:
            A_dot, B_dot = smrac._rates(last.J, last.y, last.g, u)
        else:
            A_dot, B_dot = np.zeros((3, 10)), np.zeros((3, 3))
        return np.concatenate([ac.state_derivative(truth, x, delta, d), A_dot.ravel(), B_dot.ravel(), *tail])

    z0 = [o.plant.x, smrac.A_hat.ravel(), smrac.B_hat.ravel()]
    if lagged:
        # trimmed start, as the sampled plant: the actuators rest on the first command
        u0 = ctrl.command(o.plant.x, o.maneuver.design.sample(0.0))
        z0.append(np.clip(u0, lo, hi))
        if hedge:
            z0.append(np.zeros(3))
    limit = np.radians(sc["scenario.departure_deg"])

    def departure(t, z):
        return limit - np.max(np.abs(z[:3] - o.maneuver.design.sample(t).sigma_r))
    departure.terminal = True

    sol = solve_ivp(rhs, (0.0, sc["scenario.duration"]), np.concatenate(z0), method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval, events=departure)
    if not sol.success:
        raise RuntimeError(f"continuous simulation failed: {sol.message}")
    sol.status_text = "diverged" if sol.status == 1 else "ok"
    return sol, o
