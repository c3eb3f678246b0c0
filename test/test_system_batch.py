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
LAWS = ("smrac", "dynamic_inversion", "indi", "l1", "incremental_smrac")


def _equal_to_the_loop(members):
    batched = run_batch(system_of(members[0]), members)
    for sc, b in zip(members, batched):
        s = run_sampled(sc)
        assert b.meta["engine"] == "batched"
        assert b.meta["status"] == s.meta["status"] and b.meta.get("departure_time") == s.meta.get("departure_time")
        for key in RECORDED:
            got, want = getattr(b, key), getattr(s, key)
            assert got.shape == want.shape, key
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=key)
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


def test_members_that_cannot_step_together_are_named_and_fly_one_at_a_time():
    noisy = Scenario.from_flat(dict(PLUGIN, **{"sensors.noise_sigma": [0.01]}))
    lagged = Scenario.from_flat(dict(PLUGIN, **{"actuators.delay_steps": 2}))
    basilisk = Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), {"scenario.duration": 2.0})
    assert "sensors" in runner.how_members_run(noisy)
    assert "actuators" in runner.how_members_run(lagged)
    assert "has no batch form" in runner.how_members_run(basilisk)
    assert runner.how_members_run(Scenario.from_flat(PLUGIN)) == "batched"
    assert runner.how_members_run(Scenario.from_flat(PLUGIN), "sampled") == "one member at a time (--engine sampled)"
    for sc in (noisy, lagged):          # the campaign's rows are still the loop's
        (r,) = runner.member_results([sc])
        assert r["row"]["peak_error"] == system_of(sc).record_metrics(run_sampled(sc))["peak_error"]
