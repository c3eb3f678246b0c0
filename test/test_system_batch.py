"""The class's batch engine (smrac_ros.systems.batch): members of the spacecraft and of a plug-in stepped
together equal the loop member by member, for every law, and members that cannot step together are told
apart and fly one at a time."""

import numpy as np
import pytest

from smrac_ros.campaign import runner
from smrac_ros.scenario import Scenario, shipped_config
from smrac_ros.systems import run_sampled, system_of
from smrac_ros.systems.batch import batchable, run_batch

RECORDED = ("t", "x", "eta", "ref", "u", "applied", "A_hat", "B_hat", "error", "measured", "diagnostics")
PLUGIN = {"system.name": "pointmass", "system.module": "support.pointmass_system:pointmass",
          "scenario.duration": 8.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
          "controller.Am_diag": [-1.0] * 3, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 3,
          "controller.Gamma2_diag": [0.01] * 3, "controller.indi_filter_rad_s": 20.0}
LAWS = ("smrac", "dynamic_inversion", "indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi")


def _equal_to_the_loop(members):
    batched = run_batch(system_of(members[0]), members)
    for sc, b in zip(members, batched):
        s = run_sampled(sc)
        assert b.meta["engine"] == "batched"
        assert b.meta["status"] == s.meta["status"] and b.meta.get("departure_time") == s.meta.get("departure_time")
        for key in RECORDED:
            got, want = getattr(b, key), getattr(s, key)
            assert got.shape == want.shape, key
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=key)     # 1e-9, or 1e-9 of a large value
    return batched


def _spacecraft(extra, seeds=(1, 2, 3), config="spacecraft_disturbed.yaml"):
    return [Scenario.from_yaml(shipped_config(config), dict({"plant.backend": "structured", "scenario.duration": 40.0,
                                                             "perturbation.seed": s,
                                                             "initial_errors.attitude_deg": [3.0 * s, -5.0, 5.0]},
                                                            **extra)) for s in seeds]


@pytest.mark.parametrize("law", LAWS)
def test_spacecraft_members_stepped_together_are_each_the_loops(law):
    _equal_to_the_loop(_spacecraft({"controller.law": law}))


def test_the_spacecraft_with_wheels_and_the_saturation_freeze_batch_too():
    members = _spacecraft({}, config="spacecraft_disturbed_wheels.yaml")
    assert batchable(system_of(members[0]), [system_of(sc).build(sc) for sc in members]) is None
    _equal_to_the_loop(members)
    _equal_to_the_loop(_spacecraft({"controller.law": "indi", "controller.indi_inputs": "model"}))


@pytest.mark.parametrize("law", LAWS)
def test_plug_in_members_stepped_together_are_each_the_loops(law):
    _equal_to_the_loop([Scenario.from_flat(dict(PLUGIN, **{"controller.law": law, "pointmass.error": e}))
                        for e in (0.0, 0.2, 0.4)])


def test_a_member_that_departs_ends_there_and_the_others_fly_on():
    # a force too small for the wind: that member drifts past 50 m
    members = [Scenario.from_flat(dict(PLUGIN, **over)) for over in (
        {}, {"pointmass.force_max_n": 0.01, "pointmass.wind_n": [40.0, 0.0, 0.0], "scenario.duration": 20.0}, {})]
    members[2] = Scenario.from_flat(dict(PLUGIN, **{"scenario.duration": 20.0}))
    members[0] = Scenario.from_flat(dict(PLUGIN, **{"scenario.duration": 20.0, "pointmass.error": 0.5}))
    batched = _equal_to_the_loop(members)
    assert [b.meta["status"] for b in batched] == ["ok", "diverged", "ok"]


# the class's actuators, sensors and faults, one option or several a member, beside members with none
HARDWARE = ({}, {"actuators.delay_steps": 2, "actuators.rate": [3.0], "actuators.max": [4.0]},
            {"sensors.noise_sigma": [0.01], "sensors.noise_omega": [0.02, 0.0, 0.01], "sensors.bias_omega": [0.005],
             "sensors.latency_steps": 1, "sensors.seed": 4},
            {"faults.time_s": 3.0, "faults.effectiveness": [0.5, 1.0, 0.8]},
            {"faults.time_s": 2.0, "faults.stuck": "F_y", "actuators.delay_steps": 1},
            {"faults.time_s": 2.0, "faults.parameters_fraction": 0.4, "faults.seed": 9, "sensors.noise_input": [0.05]},
            {"actuators.gain": [1.5, 1.0, 0.7]}, {"actuators.gain": [0.8] * 3, "actuators.bandwidth_rad_s": 0.0,
                                                   "actuators.delay_steps": 1},
            {"actuators.delay_steps": 1, "actuators.delay_fraction": 0.3, "actuators.rate": [3.0]},
            {"actuators.delay_fraction": 0.75})


def test_plug_in_members_with_the_class_s_hardware_step_together_as_in_the_loop():
    members = [Scenario.from_flat(dict(PLUGIN, **over)) for over in HARDWARE]
    assert runner.how_members_run(members[1]) == runner.how_members_run(members[2]) == "batched"
    _equal_to_the_loop(members)
    for law in ("indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi"):
        _equal_to_the_loop([Scenario.from_flat(dict(PLUGIN, **over, **{"controller.law": law})) for over in HARDWARE])


@pytest.mark.parametrize("law", LAWS)
def test_a_plug_in_in_the_plane_batches_with_the_class_s_hardware_as_in_the_loop(law):
    """n = 2: every per-axis key, the actuators', sensors' and faults' vectors and every law take two
    degrees of freedom, in the batch as in the loop."""
    planar = {"system.name": "planar", "system.module": "support.pointmass_system:planar",
              "scenario.duration": 6.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
              "controller.Am_diag": [-1.0] * 2, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 2,
              "controller.Gamma2_diag": [0.01] * 2, "controller.indi_filter_rad_s": 20.0, "controller.law": law}
    hardware = ({}, {"actuators.delay_steps": 2, "actuators.rate": [3.0], "actuators.max": [4.0],
                     "sensors.noise_omega": [0.02, 0.01], "sensors.seed": 4},
                {"faults.time_s": 2.0, "faults.stuck": "F_y", "faults.effectiveness": [0.5, 1.0],
                 "actuators.gain": [1.5, 0.7]})
    members = [Scenario.from_flat(dict(planar, **over)) for over in hardware]
    batched = _equal_to_the_loop(members)
    assert batched[0].x.shape[1] == 4 and batched[0].B_hat.shape[1:] == (2, 2)


def test_lagged_actuators_step_together_and_a_lag_beside_none_is_told_apart():
    lag = {"actuators.bandwidth_rad_s": 15.0, "actuators.rate": [2.0]}
    _equal_to_the_loop([Scenario.from_flat(dict(PLUGIN, **lag, **over)) for over in (
        {}, {"actuators.delay_steps": 1}, {"faults.time_s": 2.0, "faults.stuck": "F_x"})])
    mixed = [Scenario.from_flat(dict(PLUGIN, **over)) for over in ({}, lag)]
    member = system_of(mixed[0])
    assert batchable(member, [member.build(sc) for sc in mixed]) == "some members' actuators lag and some do not"
    (a, b) = runner.member_results(mixed)           # one at a time, each the loop's
    assert b["row"]["peak_error"] == member.record_metrics(run_sampled(mixed[1]))["peak_error"]


def test_spacecraft_members_with_the_class_s_hardware_step_together_as_in_the_loop():
    torque = ({}, {"actuators.delay_steps": 2, "actuators.rate": [0.5]}, {"sensors.noise_omega": [1e-4],
              "sensors.noise_sigma": [1e-4], "sensors.latency_steps": 1, "sensors.seed": 3},
              {"faults.time_s": 20.0, "faults.effectiveness": [0.5, 1.0, 1.0]},
              {"faults.time_s": 20.0, "faults.stuck": "torque_2"},
              {"faults.time_s": 20.0, "faults.parameters_fraction": 0.3, "faults.seed": 2},
              {"actuators.delay_steps": 1, "actuators.delay_fraction": 0.4})
    _equal_to_the_loop([_spacecraft(over, seeds=(s,))[0] for s, over in enumerate(torque, 1)])


def test_plants_that_cannot_be_stacked_step_one_by_one_under_the_batched_law():
    """Basilisk's hub: each member's instance steps on its own, the law once for all, each the loop's."""
    members = [Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), {"scenario.duration": 5.0,
                                                                               "perturbation.seed": s, **over})
               for s, over in ((1, {}), (2, {"actuators.delay_steps": 1}), (3, {"sensors.noise_omega": [1e-4]}))]
    assert runner.how_members_run(members[0]) == ("batched, the plants one by one (system spacecraft's BasiliskPlant "
                                                  "has no batch form)")
    _equal_to_the_loop(members)


def test_members_that_cannot_step_together_fly_one_at_a_time_and_the_campaign_says_how():
    assert runner.how_members_run(Scenario.from_flat(PLUGIN)) == "batched"
    assert runner.how_members_run(Scenario.from_flat(PLUGIN), "sampled") == "one member at a time (--engine sampled)"


def test_the_loops_gain_at_the_actuators_input_scales_the_command_they_take():
    """actuators.gain: an instantaneous actuator without limits sits at gain x the command it was given, channel
    by channel; a gain of 1 is no actuator at all (the bare plant's run, bit for bit)."""
    gain = [2.0, 1.0, 0.5]
    rec = run_sampled(Scenario.from_flat(dict(PLUGIN, **{"actuators.gain": gain, "pointmass.wind_n": [1.0, 0.0, 0.0]})))
    assert rec.meta["status"] == "ok"
    np.testing.assert_allclose(rec.applied, rec.u * np.array(gain), rtol=0, atol=1e-12)   # the rate step's s + (c - s)
    bare = run_sampled(Scenario.from_flat(PLUGIN))
    ones = run_sampled(Scenario.from_flat(dict(PLUGIN, **{"actuators.gain": [1.0] * 3})))
    np.testing.assert_array_equal(ones.x, bare.x)
    assert not np.array_equal(rec.x, bare.x)


@pytest.mark.parametrize("law", ["adaptive_indi", "rls_indi"])
def test_adaptive_indis_with_their_own_estimator_pairs_step_together_as_in_the_loop(law):
    # a pair of its own a member (one at INDI's, the default), stacked with the law
    key = "controller.lms_filter_rad_s" if law == "adaptive_indi" else "controller.rls_indi_filter_rad_s"
    _equal_to_the_loop([Scenario.from_flat(dict(PLUGIN, **{"controller.law": law, "pointmass.error": 0.3, key: w}))
                        for w in (0.0, 5.0, 12.0)])
