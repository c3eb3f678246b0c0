"""The class's actuators, sensors and faults on the systems that take them (the spacecraft and a plug-in
living only in the test folder): each does what its definition says to the recorded numbers, and is
refused in one line where a plant cannot have it."""

import math

import numpy as np
import pytest

from smrac_ros.scenario import Scenario, ScenarioError, shipped_config
from smrac_ros.systems import run_sampled
from smrac_ros.systems.actuators import ActuatedSystemPlant, InputFault
from smrac_ros.systems.hardware import damage_draw

PLUGIN = {"system.name": "pointmass", "system.module": "support.pointmass_system:pointmass",
          "scenario.duration": 6.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
          "controller.Am_diag": [-1.0] * 3, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 3,
          "controller.Gamma2_diag": [0.01] * 3}
SPACECRAFT = {"plant.backend": "structured", "scenario.duration": 30.0}


def plugin(**keys):
    return run_sampled(Scenario.from_flat(dict(PLUGIN, **keys)))


def spacecraft(config="spacecraft_disturbed.yaml", **keys):
    return run_sampled(Scenario.from_yaml(shipped_config(config), dict(SPACECRAFT, **keys)))


def test_with_every_key_at_its_default_the_run_is_the_bare_systems():
    """Nothing is put around the objects: the loop's record is the bare build's, bit for bit."""
    from smrac_ros.systems.loop import run_system
    from smrac_ros.systems.registry import system_of
    sc = Scenario.from_flat(PLUGIN)
    system = system_of(sc)
    from support.pointmass_system import build
    bare = run_system(system, sc, build(sc))
    np.testing.assert_array_equal(run_sampled(sc).x, bare.x)


@pytest.mark.parametrize("run", [plugin, spacecraft], ids=["plug-in", "spacecraft"])
def test_position_and_rate_limits_bound_what_the_actuators_give(run):
    free = run()
    top = 0.5 * np.abs(free.applied).max()
    rate = 2.0 * top                                    # the full range in a second at most
    rec = run(**{"actuators.min": [-top], "actuators.max": [top], "actuators.rate": [rate]})
    dt = rec.meta["dt"]
    assert np.abs(rec.applied).max() <= top * (1 + 1e-12)
    assert np.abs(np.diff(rec.applied, axis=0)).max() <= rate * dt * (1 + 1e-9)
    assert np.isclose(np.abs(rec.applied).max(), top)  # the limit is reached: it acted
    assert not np.array_equal(rec.x, free.x)
    # the law is told of the limits: its saturation flags go up where its command passes them
    from smrac_ros.systems.registry import shipped, load_module_system
    system = load_module_system(PLUGIN["system.module"]) if run is plugin else shipped("spacecraft")
    sat = [i for i, label in enumerate(system.diagnostic_labels()) if label.startswith("sat_")]
    assert len(sat) == 3 and rec.diagnostics[:, sat].max() == 1.0
    assert np.abs(rec.u).max() <= top * (1 + 1e-12)             # and commands within them


def test_a_transport_delay_gives_the_command_of_that_many_steps_before():
    rec = plugin(**{"actuators.delay_steps": 3})
    # to round-off: with no rate limit the position still moves as s + (c - s)
    np.testing.assert_allclose(rec.applied[3:], rec.u[:-3], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(rec.applied[:3], np.tile(rec.u[0], (3, 1)))     # trimmed start


def test_a_first_order_lag_is_the_exact_response_to_each_held_command():
    w = 8.0
    rec = plugin(**{"actuators.bandwidth_rad_s": w})
    decay = math.exp(-w * rec.meta["dt"])
    # applied[k] is where the lag is at t_k+1, after the command u_k was held over the period
    want = rec.u[1:] + (rec.applied[:-1] - rec.u[1:]) * decay
    np.testing.assert_allclose(rec.applied[1:], want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rec.applied[0], rec.u[0])


def test_the_lag_moves_inside_the_period_as_the_plant_integrates():
    """A lagged input on a plant that takes it held: each piece gets the lag's mean over the piece, so the
    plant's state is that of the exact input to far below the held-per-period error."""
    class Integrator:           # x' = u: the state is the integral of what it was given
        eta = np.zeros(0)

        def __init__(self):
            self.x = np.zeros(1)

        def step(self, u, dt):
            self.x = self.x + np.asarray(u) * dt
            return self.x.copy()
    w, dt = 20.0, 0.02
    lagged = ActuatedSystemPlant(Integrator(), [math.inf], [-math.inf], [math.inf], 4, w, 0)
    lagged.positions, lagged._first = np.zeros(1), False
    x = lagged.step(np.ones(1), dt)
    exact = dt - (1 - math.exp(-w * dt)) / w          # integral of 1 - e^(-w t) over the period
    assert abs(x[0] - exact) < 1e-6 * dt              # Simpson's rule on the exponential: O((w h)^4)
    held = (1 - math.exp(-w * dt)) * dt               # the period's end position held over it
    assert abs(x[0] - exact) < 1e-5 * abs(held - exact)
    assert abs(lagged.applied[0] - (1 - math.exp(-w * dt))) < 1e-15


class Recorder:
    """A plant that keeps what it was given."""
    eta = np.zeros(0)

    def __init__(self, n=3):
        self.given, self.damaged = [], None

    def step(self, u, dt):
        self.given.append(np.array(u))
        return np.zeros(6)

    def damage(self, dA, dB):
        self.damaged = (dA, dB)


def test_a_fault_scales_an_input_freezes_another_and_damages_the_plant_once_at_its_step():
    dA, dB = np.ones((3, 2)), 2 * np.eye(3)
    plant = ActuatedSystemPlant(Recorder(), [math.inf] * 3, [-math.inf] * 3, [math.inf] * 3, 2, 0.0, 0,
                                InputFault(step=2, effectiveness=[0.5, 1.0, 1.0], stuck=2, delta_A=dA, delta_B=dB))
    for k in range(5):
        plant.step(np.array([1.0, 1.0, float(k)]), 0.01)
        if k == 1:
            assert plant.plant.damaged is None
        if k == 2:
            assert plant.plant.damaged == (dA, dB)
    given = np.array(plant.plant.given)
    np.testing.assert_array_equal(given[:2, 0], [1.0, 1.0])
    np.testing.assert_array_equal(given[2:, 0], [0.5] * 3)           # the plant feels half
    np.testing.assert_array_equal(plant.applied[0], 1.0)            # its sensor reads what the actuator did
    np.testing.assert_array_equal(given[2:, 2], [1.0] * 3)           # frozen where it was at the fault
    np.testing.assert_array_equal(given[:2, 2], [0.0, 1.0])


def test_damage_moves_every_nonzero_entry_of_the_truth_by_at_most_the_fraction():
    A, B = np.array([[1.0, 0.0, -2.0]]), np.array([[4.0]])
    dA, dB = damage_draw(A, B, 0.3, seed=5)
    assert dA[0, 1] == 0.0
    assert np.all(np.abs(dA) <= 0.3 * np.abs(A)) and np.all(np.abs(dB) <= 0.3 * np.abs(B))
    assert np.all(dA[A != 0] != 0) and dB[0, 0] != 0


@pytest.mark.parametrize("run", [plugin, spacecraft], ids=["plug-in", "spacecraft"])
def test_each_fault_changes_the_flight_from_its_time_on(run):
    t_f = 2.0 if run is plugin else 12.0
    free = run()
    k = int(round(t_f / free.meta["dt"]))
    for keys in ({"faults.effectiveness": [0.3, 1.0, 1.0]}, {"faults.parameters_fraction": 0.5},
                 {"faults.stuck": "F_y" if run is plugin else "torque_2"}):
        rec = run(**{"faults.time_s": t_f}, **keys)
        n = min(len(rec.t), len(free.t))
        np.testing.assert_array_equal(rec.x[:k + 1], free.x[:k + 1], err_msg=str(keys))   # not before
        assert np.abs(rec.x[k + 2:n] - free.x[k + 2:n]).max() > 1e-9, keys                   # after


@pytest.mark.parametrize("run", [plugin, spacecraft], ids=["plug-in", "spacecraft"])
def test_the_sensors_give_the_law_the_truth_with_bias_noise_and_latency(run):
    free = run()
    bias = [0.01, -0.02, 0.0]
    rec = run(**{"sensors.bias_sigma": bias, "sensors.noise_omega": [1e-3], "sensors.seed": 4})
    m = 2 * len(bias)
    err = rec.measured[:, :m] - rec.x
    np.testing.assert_allclose(err[:, 0:3], np.tile(bias, (len(err), 1)), rtol=0, atol=1e-12)
    assert 0.8e-3 < err[:, 3:6].std() < 1.2e-3
    assert not np.array_equal(rec.x, free.x)                     # the law flew on what it measured
    late = run(**{"sensors.latency_steps": 2})
    np.testing.assert_array_equal(late.measured[2:, :m], late.x[:-2])
    np.testing.assert_array_equal(late.measured[:2, :m], np.tile(late.x[0], (2, 1)))


def test_the_wheel_speeds_are_a_group_of_their_own():
    rec = spacecraft("spacecraft_disturbed_wheels.yaml", **{"sensors.bias_eta": [1.0, 2.0, 3.0]})
    np.testing.assert_allclose(rec.measured[:, 6:9] - rec.eta, np.tile([1.0, 2.0, 3.0], (len(rec.t), 1)), atol=1e-9)


@pytest.mark.parametrize("keys, message", [
    ({"actuators.max": [1.0, 2.0]}, r"^actuators.max: expected 1 or 3 numbers \(one per channel: F_x, F_y, F_z\)"),
    ({"actuators.min": [1.0], "actuators.max": [0.5]}, r"^actuators.min: must be below actuators.max"),
    ({"sensors.noise_sigma": [0.1, 0.1]}, r"^sensors.noise_sigma: expected 1 or 3 numbers \(the group, or one each for x, y, z\)"),
    ({"sensors.bias_eta": [0.1, 0.1]}, r"^sensors.bias_eta: expected 1 or 0 numbers"),
    ({"faults.effectiveness": [0.5, 1.0]}, r"^faults.effectiveness: expected 3 numbers"),
    ({"faults.stuck": "rudder"}, r"^faults.stuck: 'rudder' is no input of system pointmass \(none, F_x, F_y, F_z\)"),
])
def test_a_wrong_list_or_label_is_refused_naming_the_key(keys, message):
    with pytest.raises(ScenarioError, match=message):
        plugin(**keys)


def test_what_basilisks_hub_cannot_have_is_refused_in_one_line():
    """Basilisk steps whole periods and its hub's parameters are its own: a lag and damage are refused there
    (limits, delay, sensors and the input faults work)."""
    base = {"plant.backend": "basilisk", "scenario.duration": 2.0}
    for keys, key in (({"actuators.bandwidth_rad_s": 5.0}, "actuators.bandwidth_rad_s"),
                      ({"faults.parameters_fraction": 0.2}, "faults.parameters_fraction")):
        with pytest.raises(ScenarioError, match=rf"^{key}: .*basilisk plant of system spacecraft"):
            spacecraft(**dict(base, **keys))
    rec = spacecraft(**dict(base, **{"actuators.delay_steps": 2, "faults.time_s": 1.0,
                                     "faults.effectiveness": [0.5, 1.0, 1.0]}))
    np.testing.assert_allclose(rec.applied[2:], np.clip(rec.u[:-2], -1.0, 1.0), rtol=0, atol=1e-14)


def test_the_aircraft_keeps_its_own_names_and_refuses_the_class_ones():
    for key, value in (("actuators.max", [0.1]), ("sensors.noise_omega", [0.01]), ("faults.parameters_fraction", 0.2)):
        with pytest.raises(ScenarioError, match=rf"^{key}: system aircraft does not read this key"):
            Scenario.from_flat({key: value})
    with pytest.raises(ScenarioError, match=r"^faults.stuck: 'torque_1' is no input of system aircraft"):
        Scenario.from_flat({"faults.stuck": "torque_1"})
