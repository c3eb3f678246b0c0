"""Sensors between the airplane and every law: noise with the rms asked for, constant biases, a latency
that is exactly a shifted record, the truth kept apart for every metric, and the batch equal to
run_sampled draw for draw."""

from pathlib import Path

import numpy as np
import pytest

from smrac_ros.aircraft.sensors import sensors_of
from smrac_ros.systems.batch_hardware import SensorRows
from smrac_ros.systems.sensors import ClassSensors
from smrac_ros.scenario import Scenario, ScenarioError, shipped_config
from smrac_ros.aircraft.batched import run_batched, sampled_member
from smrac_ros.aircraft.continuous import run_continuous
from smrac_ros.systems import run_sampled

REPO = Path(__file__).resolve().parents[1]
ACT = shipped_config("smrac_actuators.yaml")


def _sc(overrides, config=ACT):
    return Scenario.from_yaml(config, dict({"scenario.duration": 4.0}, **overrides))


def test_with_every_sensor_key_at_zero_the_controller_sees_the_truth_itself():
    rec = run_sampled(_sc({}))
    np.testing.assert_array_equal(rec.measured[:, :8], rec.state)
    # the measured surfaces at t_k are the actuator positions over the period before it
    np.testing.assert_array_equal(rec.measured[1:, 8:], rec.applied[:-1])
    x, eta, s = np.arange(6.0), np.arange(2.0), np.arange(3.0)
    assert sensors_of(_sc({})).measure(x, eta, s)[0] is x      # the same arrays: nothing added, not even 0.0


def test_noise_has_the_rms_asked_for_per_group_and_the_biases_are_constant():
    sigma_deg = {"attitude": 0.2, "rates": 0.5, "air_data": 1.0, "surfaces": 0.3}
    bias = {"attitude": [0.5, -0.3, 0.1], "rates": [0.2, 0.0, -0.4], "air_data": [0.25, -0.5]}
    sc = _sc({"sensors.noise_attitude_deg": sigma_deg["attitude"], "sensors.noise_rates_dps": sigma_deg["rates"],
              "sensors.noise_air_data_deg": sigma_deg["air_data"], "sensors.noise_surfaces_deg": sigma_deg["surfaces"],
              "sensors.bias_attitude_deg": bias["attitude"], "sensors.bias_rates_dps": bias["rates"],
              "sensors.bias_air_data_deg": bias["air_data"], "sensors.seed": 7, "scenario.duration": 20.0})
    rec = run_sampled(sc)
    truth = np.concatenate([rec.state[1:], rec.applied[:-1]], 1)       # the truth at t_k, k >= 1
    err = np.degrees(rec.measured[1:] - truth)
    n = len(err)
    groups = {"attitude": slice(0, 3), "rates": slice(3, 6), "air_data": slice(6, 8), "surfaces": slice(8, 11)}
    for name, cols in groups.items():
        e = err[:, cols]
        want_bias = np.array(bias.get(name, [0.0] * e.shape[1]))
        # the mean within 4 standard errors of the bias, the rms within 4 standard errors of sigma
        assert np.all(np.abs(e.mean(0) - want_bias) < 4 * sigma_deg[name] / np.sqrt(n)), name
        assert np.all(np.abs(e.std(0) / sigma_deg[name] - 1.0) < 4 / np.sqrt(2 * n)), name
    # white: no correlation from one sample to the next
    r = err[:, 3] - err[:, 3].mean()
    assert abs(np.dot(r[1:], r[:-1]) / np.dot(r, r)) < 4 / np.sqrt(n)


def test_a_latency_of_L_steps_is_the_record_shifted_by_L():
    L = 7
    rec = run_sampled(_sc({"sensors.latency_steps": L}))
    np.testing.assert_array_equal(rec.measured[L:, :8], rec.state[:-L])
    np.testing.assert_array_equal(rec.measured[:L, :8], np.repeat(rec.state[:1], L, 0))   # m_0 until one is L old
    # with noise too: what step k sees is what the sensors measured at step k - L
    noisy = run_sampled(_sc({"sensors.latency_steps": L, "sensors.noise_rates_dps": 0.5, "sensors.seed": 3}))
    instant = sensors_of(_sc({"sensors.noise_rates_dps": 0.5, "sensors.seed": 3}))
    truth_surfaces = np.vstack([np.zeros((1, 3)), noisy.applied[:-1]])
    m = np.array([np.concatenate(instant.measure(x[:6], x[6:], s)) for x, s in zip(noisy.state, truth_surfaces)])
    np.testing.assert_array_equal(noisy.measured[L:], m[:-L])


def test_the_same_seed_gives_the_same_noise_whatever_else_changes():
    a = run_sampled(_sc({"sensors.noise_rates_dps": 0.5, "sensors.seed": 11}))
    b = run_sampled(_sc({"sensors.noise_rates_dps": 0.5, "sensors.seed": 11, "controller.adapt": False}))
    c = run_sampled(_sc({"sensors.noise_rates_dps": 0.5, "sensors.seed": 12}))
    na, nb, nc = (r.measured[:, 3:6] - r.x[:, 3:6] for r in (a, b, c))
    np.testing.assert_allclose(na, nb, rtol=0, atol=1e-15)        # common random numbers across laws
    assert not np.allclose(na, nc)


def test_every_metric_is_taken_on_the_truth():
    from smrac_ros.aircraft.campaign import flat_metrics
    sc = _sc({"sensors.noise_attitude_deg": 2.0, "sensors.seed": 5})
    noisy = run_sampled(sc)
    assert np.max(np.abs(noisy.measured[:, :3] - noisy.x[:, :3])) > np.radians(4.0)   # what the law saw
    peak = np.degrees(np.max(np.abs(noisy.x[:, :3] - noisy.ref[:, :3])))
    for result in run_batched([sc], keep="metrics") + [sampled_member(sc, keep="metrics")]:
        assert flat_metrics(result)["all.attitude.peak"] == pytest.approx(peak, abs=1e-9)


def test_the_batch_equals_run_sampled_with_sensors_draw_for_draw():
    scs = [_sc({"sensors.noise_rates_dps": 0.3, "sensors.noise_air_data_deg": 0.4, "sensors.noise_surfaces_deg": 0.2,
                "sensors.latency_steps": L, "sensors.seed": s, "sensors.bias_attitude_deg": [0.2, -0.1, 0.0],
                "perturbation.seed": s}) for L, s in ((0, 1), (4, 2), (9, 3))]
    scs.append(_sc({}))                                  # an ideal member in the same batch
    for sim, bat in zip([run_sampled(sc) for sc in scs], run_batched(scs)):
        assert bat.meta["engine"] == "batched"
        for key in ("x", "eta", "u", "applied", "A_hat", "B_hat", "measured"):
            np.testing.assert_allclose(getattr(bat, key), getattr(sim, key), rtol=0, atol=1e-9, err_msg=key)


def test_batched_sensors_draw_what_each_members_sensors_draw_also_once_members_are_dropped():
    def members():
        return [ClassSensors(3, 2, 3, {"omega": 0.01}, {}, 2, 4), ClassSensors(3, 2, 3, {}, {}, 0, 0),
                ClassSensors(3, 2, 3, {"sigma": 0.02, "input": 0.01}, {"omega": [0.01, 0.0, 0.0]}, 0, 9),
                ClassSensors(3, 2, 3, {"eta": 0.03}, {"eta": [0.02, 0.0]}, 5, 11)]
    single, batch = members(), SensorRows(members(), 3, 2, 3)
    rows = np.arange(4)
    rng = np.random.default_rng(0)
    for k in range(600):                               # past two noise blocks
        if k == 300:                                   # the batch drops members 1 and 2 (departed)
            batch.keep_rows(np.array([0, 3]))
            rows = np.array([0, 3])
        x, eta, s = rng.standard_normal((4, 6)), rng.standard_normal((4, 2)), rng.standard_normal((4, 3))
        seen = batch.measure(x[rows], eta[rows], s[rows])
        for row, i in enumerate(rows):
            for b, m in zip(seen, single[i].measure(x[i], eta[i], s[i])):
                np.testing.assert_array_equal(b[row], m)
        for i in set(range(4)) - set(rows):            # a dropped member's own sensors go on alone
            single[i].measure(x[i], eta[i], s[i])


def test_the_continuous_simulator_refuses_sensors_naming_the_key():
    with pytest.raises(ScenarioError, match=r"sensors.noise_rates_dps: 0.5: sensors are sampled"):
        run_continuous(_sc({"sensors.noise_rates_dps": 0.5}, shipped_config("paper_disturbed.yaml")))


def test_bad_sensor_values_are_refused_naming_the_key():
    with pytest.raises(ScenarioError, match=r"sensors.noise_rates_dps: -1.0 is outside"):
        _sc({"sensors.noise_rates_dps": -1.0})
    with pytest.raises(ScenarioError, match=r"sensors.bias_air_data_deg: expected 2 numbers"):
        _sc({"sensors.bias_air_data_deg": [1.0, 2.0, 3.0]})
