"""Faults in flight: a surface that loses effectiveness (B's column scaled; on JSBSim, the deflection the
aerodynamics see), a stuck surface, and damage (a second draw of the derivatives), from faults.time_s on,
in every plant; the measured surface positions stay what the actuator did."""


import numpy as np
import pytest

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.plant import AircraftPlant
from smrac_ros.scenario import Scenario, shipped_config
from smrac_ros.aircraft.batched import run_batched
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled

ACT = shipped_config("smrac_actuators.yaml")


def _sc(overrides, config=ACT):
    return Scenario.from_yaml(config, dict({"scenario.duration": 4.0, "faults.time_s": 2.0}, **overrides))


def test_without_a_fault_nothing_changes_and_with_one_nothing_changes_before_it():
    assert build(_sc({})).plant.fault is None
    clean = run_sampled(_sc({}))
    hit = run_sampled(_sc({"faults.effectiveness": [0.3, 1.0, 0.6]}))
    k = int(round(2.0 / clean.meta["dt"]))
    for key in ("x", "eta", "u", "applied", "A_hat", "B_hat"):
        np.testing.assert_array_equal(getattr(hit, key)[:k + 1], getattr(clean, key)[:k + 1])
    assert not np.allclose(hit.x[k + 2:], clean.x[k + 2:])


def test_lost_effectiveness_is_the_true_b_column_scaled():
    sc = _sc({"faults.effectiveness": [0.4, 1.0, 0.7], "faults.time_s": 0.0})
    o = build(sc)
    # the same airplane with B's aileron and elevator columns scaled, no fault object
    P = o.truth.with_derivatives(dict(o.truth.derivatives, lda=0.4 * o.truth["lda"], nda=0.4 * o.truth["nda"],
                                      mde=0.7 * o.truth["mde"]))
    twin = AircraftPlant(P, o.plant.x.copy(), o.plant.d.copy(), sc["scenario.plant_substeps"],
                         sc["actuators.bandwidth_rad_s"], sc["actuators.delay_steps"])
    rng = np.random.default_rng(1)
    for _ in range(200):
        u = rng.uniform(-0.2, 0.2, 3)
        o.plant.step(u, 0.01)
        twin.step(u, 0.01)
        np.testing.assert_allclose(o.plant.x, twin.x, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(o.plant.surfaces, twin.surfaces)   # the sensors read what moved


def test_a_stuck_surface_stays_where_it_was_and_its_sensor_says_so():
    rec = run_sampled(_sc({"faults.stuck": "rudder"}))
    k = int(round(2.0 / rec.meta["dt"]))
    assert np.all(rec.applied[k:, 1] == rec.applied[k - 1, 1])
    assert np.ptp(rec.applied[k:, 0]) > 0 and np.ptp(rec.u[k:, 1]) > 0     # the others move, the law still asks
    np.testing.assert_array_equal(rec.measured[k + 1:, 9], rec.applied[k:-1, 1])


def test_damage_is_a_second_draw_of_the_derivatives_from_the_fault_on():
    sc = _sc({"faults.derivatives_fraction": 0.3, "faults.derivatives_seed": 9}, shipped_config("paper_disturbed.yaml"))
    o = build(sc)
    damaged = o.plant.fault.damaged
    ratios = [damaged[k] / o.truth[k] for k in ("lb", "mde", "ndr")]
    assert all(0.7 <= r <= 1.3 for r in ratios) and len(set(ratios)) == 3
    assert damaged["i1"] == o.truth["i1"]                          # only the perturbed derivatives
    other = build(_sc({"faults.derivatives_fraction": 0.3, "faults.derivatives_seed": 10})).plant.fault.damaged
    assert other["lb"] != damaged["lb"]
    rec = run_sampled(sc)
    k = int(round(2.0 / rec.meta["dt"]))
    # after the fault the plant flies the damaged airplane: replay the record's surfaces through it
    twin = AircraftPlant(damaged, rec.state[k], o.plant.d, sc["scenario.plant_substeps"])
    assert sc["actuators.bandwidth_rad_s"] == 0         # surfaces held over the period: replayable
    twin.integrate(rec.applied[k], rec.meta["dt"])
    np.testing.assert_allclose(twin.x, rec.state[k + 1], rtol=0, atol=1e-12)
    undamaged = AircraftPlant(o.truth, rec.state[k], o.plant.d, sc["scenario.plant_substeps"])
    undamaged.integrate(rec.applied[k], rec.meta["dt"])
    assert np.max(np.abs(undamaged.x - rec.state[k + 1])) > 1e-9
    # the same draw as body moments: the angular acceleration it adds is the damaged model's minus the true one's
    fault = o.plant.fault
    x, delta = rec.state[k + 3], rec.applied[k + 3]
    m_t, m_d = ac.structured_model(o.truth), ac.structured_model(damaged)
    g_t, g_d = m_t.g(x[0:3], x[3:6], x[6:8]), m_d.g(x[0:3], x[3:6], x[6:8])
    np.testing.assert_allclose(fault.damage_accel(x, delta),
                               (ac.a_matrix(damaged).dot(g_d) + ac.b_matrix(damaged).dot(delta))
                               - (ac.a_matrix(o.truth).dot(g_t) + ac.b_matrix(o.truth).dot(delta)), atol=1e-12)


@pytest.mark.parametrize("law", ["smrac", "indi", "l1", "dynamic_inversion"])
def test_the_batch_flies_every_fault_under_every_law_as_run_sampled_does(law):
    faults = [{"faults.effectiveness": [0.5, 1.0, 1.0]}, {"faults.effectiveness": [1.0, 0.3, 0.6]},
              {"faults.stuck": "rudder"}, {"faults.stuck": "aileron", "faults.time_s": 0.0},
              {"faults.derivatives_fraction": 0.3}, {}]
    scs = [_sc(dict(f, **{"controller.law": law, "perturbation.seed": i + 1})) for i, f in enumerate(faults)]
    sims = [run_sampled(sc) for sc in scs]
    for sim, bat in zip(sims, run_batched(scs)):
        assert bat.meta["engine"] == "batched"
        for key in ("x", "eta", "u", "applied", "A_hat", "B_hat", "diagnostics"):
            np.testing.assert_allclose(getattr(bat, key), getattr(sim, key), rtol=0, atol=1e-9, err_msg=key)


def test_on_jsbsim_the_aerodynamics_see_the_scaled_deflection_and_the_sensor_the_actuator():
    sc = Scenario.from_yaml(shipped_config("f16_smrac.yaml"),
                            {"scenario.duration": 0.5, "faults.time_s": 0.2, "faults.effectiveness": [1.0, 1.0, 0.5]})
    o = build(sc)
    p = o.plant
    for k in range(50):
        u = np.array([0.0, 0.0, 0.02])
        p.step(u, 0.01)
        absolute = p.surfaces[2] + p.trim_surfaces[2]
        seen = p.fdm["fcs/elevator-pos-rad"]
        want = absolute * (0.5 if k >= 20 else 1.0)
        if p._stage_u is None:
            assert seen == pytest.approx(want, abs=1e-12), k
        else:          # lagged: the last substep's stage position, scaled
            stage = p._stage_u[-2][2] + p.trim_surfaces[2]
            assert seen == pytest.approx(stage * (0.5 if k >= 20 else 1.0), abs=1e-12), k


def test_on_jsbsim_damage_enters_as_the_identified_models_change_in_body_moments():
    sc = Scenario.from_yaml(shipped_config("f16_smrac.yaml"),
                            {"scenario.duration": 0.3, "faults.time_s": 0.1, "faults.derivatives_fraction": 0.3})
    o = build(sc)
    p = o.plant
    prop = "external_reactions/smrac_disturbance_{}/magnitude-lbsft"
    u = np.array([0.01, -0.01, 0.02])
    for k in range(30):
        x = p.x.copy()
        p.step(u, 0.01)
        moments = np.array([p.fdm[prop.format(a)] for a in ("roll", "pitch", "yaw")])
        accel = p.d + (p.fault.damage_accel(x, p.surfaces) if k >= 10 else 0.0)
        np.testing.assert_allclose(moments, p._inertia @ accel, rtol=1e-12, atol=1e-9)
    assert np.abs(p.fault.damage_accel(x, p.surfaces)).max() > 1e-4       # the draw changes something
