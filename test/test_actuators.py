"""The actuator model (delay, lag, rate and position limits) and the plant that integrates through it."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smrac_ros.aircraft import model as ac
from smrac_ros.systems.actuators import ActuatorModel, lag_position
from smrac_ros.aircraft.plant import AircraftPlant
from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled

F16 = {"actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": [80.0, 120.0, 60.0]}


@pytest.mark.parametrize("delta0, target, rate", [(0.0, 0.3, math.inf), (0.0, 0.3, 1.0), (0.2, -0.4, 0.5),
                                                  (0.1, 0.1001, 0.5)])
def test_lag_position_solves_the_rate_limited_lag(delta0, target, rate):
    w = 20.2
    sol = solve_ivp(lambda t, d: [np.clip(w * (target - d[0]), -rate, rate)], (0.0, 0.5), [delta0],
                    method="LSODA", rtol=1e-11, atol=1e-13, dense_output=True, max_step=1e-3)
    for tau in (0.0, 0.003, 0.01, 0.05, 0.2, 0.5):
        assert lag_position(delta0, target, w, rate, tau) == pytest.approx(sol.sol(tau)[0], abs=1e-8)
    # never past the target, and on the rate limit its speed is the limit
    assert abs(lag_position(delta0, target, w, rate, 10.0) - target) < 1e-12
    h = 1e-4
    assert abs(lag_position(delta0, target, w, rate, h) - delta0) <= rate * h * (1 + 1e-9)


def test_delay_line_shifts_the_command_by_whole_steps_from_a_trimmed_start():
    act = ActuatorModel(0.0, 3, [math.inf] * 3, [-1.0] * 3, [1.0] * 3)
    out = [act.delayed([0.1 * k, 0.0, -0.1 * k])[0] for k in range(8)]
    assert out == pytest.approx([0.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4])


def test_a_fractional_delay_interpolates_the_two_held_commands_it_falls_between():
    """(D + f) steps: (1 - f) u_{k-D} + f u_{k-D-1}, the trimmed start held; a ramp comes out D + f steps late."""
    act = ActuatorModel(0.0, 2.25, [math.inf] * 3, [-1.0] * 3, [1.0] * 3)
    assert (act.delay_steps, act.delay_fraction) == (2, 0.25)
    out = [act.delayed([0.1 * k, 0.0, 0.0])[0] for k in range(8)]
    assert out == pytest.approx([0.0, 0.0, 0.0, 0.075, 0.175, 0.275, 0.375, 0.475], abs=1e-15)


@pytest.mark.parametrize("steps", [0.3, 1.5, 2.9])
def test_a_fractional_delay_lags_a_sinusoid_by_its_delay_to_second_order(steps):
    """The phase of the delayed command's fundamental is omega (D + f) dt, to O((omega dt)^2) of it."""
    dt, omega = 0.01, 2 * math.pi * 2.5                       # omega dt = 0.157
    act = ActuatorModel(0.0, steps, [math.inf], [-10.0], [10.0])
    k = np.arange(4000)
    u = np.sin(omega * k * dt)
    y = np.array([act.delayed([v])[0] for v in u])
    basis = np.exp(-1j * omega * k * dt)[400:]
    lag = np.angle(np.sum(u[400:] * basis) / np.sum(y[400:] * basis))
    assert lag == pytest.approx(omega * steps * dt, rel=(omega * dt) ** 2)


def _plant(bandwidth=0.0, delay=0, rate=np.inf):
    P = ac.parameter_set("A")
    P.surface_rate = np.full(3, rate)
    return AircraftPlant(P, np.array([0.1, 0.05, 0.0, 0.02, 0.01, -0.01, 0.06, 0.01]), np.radians([6.0] * 3),
                         4, bandwidth, delay)


def _commands(n):
    k = np.arange(n)[:, None]
    return 0.1 * np.sin(0.37 * k + np.array([0.0, 1.0, 2.0])) + 0.02 * (k % 7 == 0)


def test_lagged_plant_equals_the_augmented_ode():
    """Airframe and actuator as one ODE, solved tightly, against the plant's closed-form lag + RK4.

    The lag itself is exact (1e-10). The airframe is within 1e-7 rad: a rate-limit corner inside
    an RK4 substep costs the quadrature its 4th order there (the plant's own ZOH integration
    error is of the same size, ~1e-8 deg per run at 4 substeps).
    """
    w, dt = 20.2, 0.01
    plant = _plant(w, 0, np.radians(60.0))
    P = plant.params
    cmds = _commands(40)
    plant.step(cmds[0], dt)                            # trimmed start: the actuator rests on u_0
    x, delta = plant.x.copy(), plant.surfaces.copy()
    rate = np.radians(60.0)
    for u in cmds[1:]:
        u_lim = np.clip(u, P.surface_min, P.surface_max)

        def f(t, z):
            return np.concatenate([ac.state_derivative(P, z[:8], z[8:], plant.d),
                                   np.clip(w * (u_lim - z[8:]), -rate, rate)])
        sol = solve_ivp(f, (0.0, dt), np.concatenate([x, delta]), method="LSODA", rtol=1e-12, atol=1e-14,
                        max_step=dt / 50)
        x, delta = sol.y[:8, -1], sol.y[8:, -1]
        plant.step(u, dt)
        np.testing.assert_allclose(plant.surfaces, delta, rtol=0, atol=1e-10)
        np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-7)


def test_delay_steps_shift_the_surfaces_by_whole_steps():
    dt, cmds = 0.01, _commands(60)
    for bandwidth in (0.0, 20.2):
        ref, delayed = _plant(bandwidth), _plant(bandwidth, delay=4)
        s_ref, s_del = [], []
        for u in cmds:
            ref.step(u, dt)
            delayed.step(u, dt)
            s_ref.append(ref.surfaces.copy())
            s_del.append(delayed.surfaces.copy())
        s_ref, s_del = np.array(s_ref), np.array(s_del)
        np.testing.assert_array_equal(s_del[4:], s_ref[:-4])
        np.testing.assert_array_equal(s_del[:4], np.repeat(s_ref[:1], 4, axis=0))


def test_defaults_are_the_instantaneous_actuator_bit_for_bit():
    sc = Scenario.from_yaml("config/paper_disturbed.yaml", {"scenario.duration": 2.0})
    explicit = Scenario.from_yaml("config/paper_disturbed.yaml", {"scenario.duration": 2.0,
                                                                  "actuators.bandwidth_rad_s": 0.0,
                                                                  "actuators.delay_steps": 0})
    a, b = run_sampled(sc), run_sampled(explicit)
    np.testing.assert_array_equal(a.x, b.x)
    # and the held surfaces are the position-limited command, as before the actuator model (to the
    # round-off of s + (u - s) in the per-step rate limit, which is infinite here)
    P = build(sc).nominal
    np.testing.assert_allclose(a.applied, np.clip(a.u, P.surface_min, P.surface_max), rtol=0, atol=1e-17)


def test_actuator_keys_are_validated_by_name():
    with pytest.raises(ScenarioError, match="actuators.bandwidth_rad_s"):
        Scenario.from_yaml("config/paper_disturbed.yaml", {"actuators.bandwidth_rad_s": -1.0})
    with pytest.raises(ScenarioError, match="actuators.delay_steps"):
        Scenario.from_yaml("config/paper_disturbed.yaml", {"actuators.delay_steps": 2.5})
    # a lag faster than the plant's substeps resolve is refused, naming the keys to change
    with pytest.raises(ScenarioError, match="actuators.bandwidth_rad_s.*scenario.plant_substeps"):
        Scenario.from_yaml("config/paper_disturbed.yaml", {"actuators.bandwidth_rad_s": 500.0})
    Scenario.from_yaml("config/paper_disturbed.yaml", {"actuators.bandwidth_rad_s": 500.0,
                                                       "scenario.plant_substeps": 16})


def test_recorded_surfaces_are_the_actuator_outputs():
    rec = run_sampled(Scenario.from_yaml("config/smrac_actuators.yaml", {"scenario.duration": 3.0}))
    # the lag makes them differ from the command; the rate limits hold between samples
    assert np.abs(rec.applied - rec.u).max() > np.radians(0.5)
    rate = np.radians([80.0, 120.0, 60.0])
    assert np.all(np.abs(np.diff(rec.applied, axis=0)) <= rate * 0.01 + 1e-12)
