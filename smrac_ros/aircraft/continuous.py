"""Continuous-time simulator: the controller inside the ODE right-hand side (the theory's setting).

Tracks the continuous design reference (``Maneuver``). Surface position limits are applied. With
``actuators.bandwidth_rad_s`` > 0 the three actuator positions are states of the ODE,
delta' = clip(w (clamp(u) - delta), -rate, rate) (the sampled plant's model, ``actuator.py``);
without a lag, rate limits need actuator states and are not modelled. ``actuators.delay_steps``
delays the command by that many control periods: a delay differential equation, integrated by
the method of steps (one solve per delay interval, the previous interval's dense output giving the
delayed state, hence the delayed command). The hedged law carries its hedge state e_h. The discrete
low-pass filter of the adaptive part and the per-step projection box are sampled-data constructs and
are refused here, naming the key.
A run that loses control (an attitude error beyond ``scenario.departure_deg``) stops there, with
``sol.status_text`` "diverged" (else "ok"), as the sampled simulator does.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.integrate._ivp.ivp import OdeResult

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft import keys
from smrac_ros.aircraft.keys import SAMPLED_DATA_LAWS
from smrac_ros.scenario import SCHEMA, Scenario, ScenarioError
from smrac_ros.aircraft.build import build
from smrac_ros.systems.hardware import delay_steps


def run_continuous(sc: Scenario, t_eval=None, rtol: float = 1e-9, atol: float = 1e-11):
    """Integrate [x (8), A_hat (30, or 3 x 10+k), B_hat (9)] (+ delta (3) with a lag, + e_h (3) with the hedge).

    Returns the solution (``t``, ``y``, ``status_text``; ``t_eval`` points, or the solver's) and
    the run objects.
    """
    if sc["plant.backend"] != "structured":
        raise ScenarioError(f"plant.backend: {sc['plant.backend']} steps its own integrator at fixed steps; the "
                            f"continuous simulator needs the structured plant's ODE (use run_sampled / simulate)")
    if sc["controller.law"] in SAMPLED_DATA_LAWS:
        raise ScenarioError(f"controller.law: {sc['controller.law']} is a sampled-data law (filters and a "
                            f"piecewise-constant adaptation at the control rate); use run_sampled / simulate")
    for key in ("controller.filter_bandwidth_rad_s", "controller.box_fraction"):
        if sc[key]:
            raise ScenarioError(f"{key}: {sc[key]} is a sampled-data construct (applied per control step) the "
                                f"continuous simulator does not model; use run_sampled (simulate) or set it to 0")
    o = build(sc)
    if not o.sensors.ideal:
        key = next(f.key for f in SCHEMA + keys.FIELDS if f.key.startswith("sensors.") and f.key != "sensors.seed"
                   and sc[f.key] != f.default)
        raise ScenarioError(f"{key}: {sc[key]}: sensors are sampled per control step; the continuous simulator "
                            f"sees the truth (use run_sampled / simulate, or set the sensors.* keys to 0)")
    ctrl = o.controller
    smrac = ctrl.smrac
    truth, d = o.truth, o.plant.d
    act = o.plant.actuator
    lagged = act.lagged
    tau = delay_steps(sc) * sc.dt_ns * 1e-9
    hedge = smrac.gains.hedge
    if hedge and not (lagged or tau):
        raise ScenarioError("controller.hedge: in continuous time an instantaneous, undelayed actuator puts the "
                            "command itself on the surfaces: nothing to hedge (set actuators.bandwidth_rad_s or "
                            "actuators.delay_steps)")
    rate = np.array(act.rate)
    lo, hi = np.array(act.lo), np.array(act.hi)
    design = o.maneuver.design

    nA = smrac.A_hat.size                    # 30, or more with the extra pitch terms
    iB = 8 + nA

    def command(t, z):
        smrac.A_hat = z[8:iB].reshape(smrac.A_hat.shape)
        smrac.B_hat = z[iB:iB + 9].reshape(3, 3)
        return ctrl.command(z[:6], z[6:8], design.sample(t))

    z0 = [o.plant.x, smrac.A_hat.ravel(), smrac.B_hat.ravel()]
    u0 = command(0.0, np.concatenate(z0))         # trimmed start: the actuators rest on the first command
    if lagged:
        z0.append(np.clip(u0, lo, hi))
    if hedge:
        z0.append(np.zeros(3))
    z0 = np.concatenate(z0)

    def rhs(t, z, past):
        # the delayed command first, so that the law's signals (smrac.last) are those of time t
        u_act = None
        if tau:
            u_act = u0 if t <= tau else command(t - tau, past(t - tau))
        u = command(t, z)
        if u_act is None:
            u_act = u
        tail = []
        if lagged:
            delta = z[iB + 9:iB + 12]
            tail.append(np.clip(act.bandwidth * (np.clip(u_act, lo, hi) - delta), -rate, rate))
        else:
            delta = u_act
        last = smrac.last
        if hedge:
            e_h = z[-3:]
            A_dot, B_dot = smrac.adaptation_rates(u, delta, e_h)
            # e_h' = A_m e_h + J B_hat (delta - u) (SmracController: hedge)
            tail.append(smrac.gains.Am.dot(e_h) + last.J.dot(smrac.B_hat.dot(delta - u)))
        else:
            A_dot, B_dot = smrac.adaptation_rates(u)
        return np.concatenate([ac.state_derivative(truth, z[:8], delta, d), A_dot.ravel(), B_dot.ravel(), *tail])

    limit = np.radians(sc["scenario.departure_deg"])

    def departure(t, z):
        return limit - np.max(np.abs(z[:3] - design.sample(t).sigma_r))
    departure.terminal = True

    T = sc["scenario.duration"]
    edges = [0.0, T] if not tau else list(np.arange(0.0, T, tau)) + [T]
    t_eval = None if t_eval is None else np.asarray(t_eval, dtype=float)
    ts, ys, status, past = [], [], 0, None
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        seg_eval = None
        if t_eval is not None:
            last_seg = i == len(edges) - 2
            seg_eval = t_eval[(t_eval >= a) & ((t_eval <= b) if last_seg else (t_eval < b))]
        sol = solve_ivp(lambda t, z, p=past: rhs(t, z, p), (a, b), z0, method="DOP853", rtol=rtol, atol=atol,
                        t_eval=seg_eval, events=departure, dense_output=bool(tau))
        if not sol.success:
            raise RuntimeError(f"continuous simulation failed: {sol.message}")
        ts.append(sol.t)
        ys.append(sol.y)
        if sol.status == 1:
            status = 1
            break
        if tau:
            past, z0 = sol.sol, sol.sol(b)
    out = OdeResult(t=np.concatenate(ts), y=np.concatenate(ys, axis=1), status=status, success=True,
                    message="departure" if status else "done")
    out.status_text = "diverged" if status == 1 else "ok"
    return out, o
