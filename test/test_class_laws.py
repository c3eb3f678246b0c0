"""The class's INDI on any system of the class's hardware: it flies the plug-in and the spacecraft from their
own SMRAC law's model, rejects a constant disturbance that dynamic inversion keeps, and goes through
the campaign's comparison like any law."""


import math

import numpy as np
import pytest

from smrac_ros.scenario import Scenario, ScenarioError, shipped_config
from smrac_ros.systems import run_sampled, system_of
from smrac_ros.systems.class_laws import ClassIndi

PLUGIN = {"system.name": "pointmass", "system.module": "support.pointmass_system:pointmass",
          "scenario.duration": 20.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
          "controller.Am_diag": [-1.0] * 3, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 3,
          "controller.Gamma2_diag": [0.01] * 3, "controller.indi_filter_rad_s": 20.0}


def test_indi_rejects_the_constant_wind_that_dynamic_inversion_keeps():
    """omega_dot_f holds the plant's whole response, the wind's force included, so the increment cancels
    it; dynamic inversion on the known model (no wind column) keeps a steady error."""
    runs = {law: run_sampled(Scenario.from_flat(dict(PLUGIN, **{"controller.law": law, "pointmass.wind_n": [3.0, -2.0, 1.0]})))
            for law in ("indi", "dynamic_inversion")}
    final = {law: float(r.error[-100:].max()) for law, r in runs.items()}
    assert all(r.meta["status"] == "ok" for r in runs.values())
    assert final["indi"] < 0.1 * final["dynamic_inversion"], final
    np.testing.assert_array_equal(runs["indi"].B_hat[-1], runs["indi"].B_hat[0])     # INDI learns nothing


def test_indi_is_built_on_the_systems_own_law_and_reports_the_class_diagnostics():
    from smrac_ros.systems.registry import system_of
    sc = Scenario.from_flat(dict(PLUGIN, **{"controller.law": "indi"}))
    system = system_of(sc)
    o = system.build(sc)
    assert isinstance(o.controller, ClassIndi)
    from support.pointmass_system import build
    known = build(Scenario.from_flat(PLUGIN)).controller.smrac
    np.testing.assert_array_equal(o.controller.B_0[0], known.B_0)
    rec = run_sampled(sc)
    # the class's diagnostics, then INDI's own signals over the system's labels
    labels = o.controller.diagnostic_labels
    assert labels[:len(system.diagnostic_labels())] == system.diagnostic_labels()
    assert labels[len(system.diagnostic_labels()):] == tuple(
        f"{what}_{w}" for what in ("nu", "omega_dot_f") for w in system.omega_labels) + tuple(
        f"delta_f_{u}" for u in system.input_labels)
    assert rec.diagnostics.shape[1] == len(labels)
    # nu is SMRAC's desired acceleration: its column is what the law inverted, finite from the first step
    nu = rec.diagnostics[:, labels.index("nu_v_x"):labels.index("nu_v_z") + 1]
    assert np.isfinite(nu).all() and np.abs(nu).max() > 0
    # the command stays within the input limits the law was built with (the point mass's 50 N)
    assert np.abs(rec.u).max() <= 50.0


def test_the_spacecraft_flies_indi_on_its_nearest_mrp_set_and_basilisks_laws_stay_its_own():
    rec = run_sampled(Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"),
                                         {"controller.law": "indi", "plant.backend": "structured",
                                          "controller.indi_filter_rad_s": 10.0}))
    assert rec.meta["status"] == "ok" and rec.error[-100:].max() < 0.01
    with pytest.raises(ScenarioError, match=r"^controller.initial_estimates_file: controller.law indi does not start from saved"):
        run_sampled(Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"),
                                       {"controller.law": "indi", "controller.initial_estimates_file": "x.yaml"}))


def test_a_law_the_system_does_not_fly_is_refused_naming_its_laws():
    with pytest.raises(ScenarioError, match=r"^controller.law: 'mrp_feedback' is no law of system pointmass; it flies "
                                            r"smrac, dynamic_inversion, indi, l1, incremental_smrac, adaptive_indi, rls_indi$"):
        Scenario.from_flat(dict(PLUGIN, **{"controller.law": "mrp_feedback"}))
    with pytest.raises(ScenarioError, match=r"^plant.backend: 'jsbsim' is no plant of system pointmass; it flies "
                                            r"structured$"):
        Scenario.from_flat(dict(PLUGIN, **{"plant.backend": "jsbsim"}))


@pytest.mark.parametrize("law", ["indi", "incremental_smrac", "adaptive_indi", "rls_indi"])
def test_the_laws_own_model_of_the_actuators_stands_in_for_position_sensors(law):
    """controller.indi_inputs "model": the law drives its own copy of the scenario's actuators (lag, rate and
    position limits, delay). With exact sensors that copy is where the actuators are, so the run is the
    measured one bit for bit; with noisy position sensors, the modelled law never sees the noise."""
    keys = dict(PLUGIN, **{"controller.law": law, "pointmass.wind_n": [3.0, -2.0, 1.0], "actuators.bandwidth_rad_s": 30.0,
                           "actuators.rate": [40.0], "actuators.max": [20.0], "actuators.min": [-20.0],
                           "actuators.delay_steps": 1, "scenario.plant_substeps": 4})
    runs = {inputs: run_sampled(Scenario.from_flat(dict(keys, **{"controller.indi_inputs": inputs})))
            for inputs in ("measured", "model")}
    assert runs["measured"].meta["status"] == "ok"
    np.testing.assert_array_equal(runs["model"].u, runs["measured"].u)
    noisy = {inputs: run_sampled(Scenario.from_flat(dict(keys, **{"controller.indi_inputs": inputs,
                                                                  "sensors.noise_input": [0.5], "sensors.seed": 3})))
             for inputs in ("measured", "model")}
    np.testing.assert_array_equal(noisy["model"].u, runs["model"].u)
    assert not np.array_equal(noisy["measured"].u, runs["measured"].u)


def test_the_aircraft_names_the_input_model_its_own_way():
    with pytest.raises(ScenarioError, match=r"^controller.indi_inputs: system aircraft does not read this key"):
        Scenario.from_flat({"controller.law": "indi", "controller.indi_inputs": "model"})
    assert Scenario.from_flat({"controller.law": "indi", "controller.indi_surfaces": "model"})["controller.indi_surfaces"] == "model"


def test_l1_learns_the_wind_as_its_lumped_uncertainty_and_removes_most_of_its_error():
    """sigma_hat settles at e^(-a T) of a constant uncertainty (the piecewise-constant law), so L1 removes
    most of the steady error dynamic inversion keeps, and its sigma_hat points along the wind's force."""
    wind = [3.0, -2.0, 1.0]
    keys = {"pointmass.wind_n": wind, "controller.l1_bandwidth_rad_s": 5.0, "controller.l1_predictor_pole_rad_s": 3.0}
    runs = {law: run_sampled(Scenario.from_flat(dict(PLUGIN, **keys, **{"controller.law": law})))
            for law in ("l1", "dynamic_inversion")}
    final = {law: float(r.error[-100:].max()) for law, r in runs.items()}
    assert final["l1"] < 0.1 * final["dynamic_inversion"], final
    from smrac_ros.systems.registry import system_of
    sc = Scenario.from_flat(dict(PLUGIN, **keys, **{"controller.law": "l1"}))
    o = system_of(sc).build(sc)
    from smrac_ros.systems.loop import run_system
    run_system(system_of(sc), sc, o)
    # the wind's acceleration on the known model: force / known mass (pointmass.error: the known mass is 1.3 m)
    along = o.controller.sigma_hat @ np.array(wind) / (np.linalg.norm(o.controller.sigma_hat) * np.linalg.norm(wind))
    assert along > 0.9


def test_the_incremental_smrac_learns_the_mass_it_was_told_wrong_where_the_flight_excites_it():
    """The known mass is 30 % off (B_0 = I / 1.3 m). The circle moves the force on x and y all the time, and
    the estimator's B_hat comes to the truth's there; the steady climb never changes the force on z, so
    nothing is learned of it (no persistent excitation) and B_hat stays near B_0. All within the box."""
    keys = {"pointmass.error": 0.3, "controller.law": "incremental_smrac", "scenario.duration": 40.0}
    rec = run_sampled(Scenario.from_flat(dict(PLUGIN, **keys)))
    truth, start, end = np.diag(rec.B_true), np.diag(rec.B_hat[0]), np.diag(rec.B_hat[-1])
    assert rec.meta["status"] == "ok"
    np.testing.assert_allclose(end[:2], truth[:2], rtol=0.03)
    assert abs(start[0] - truth[0]) > 0.2 * truth[0]                     # it did have to learn
    assert abs(end[2] - start[2]) < 0.05 * start[2]
    assert np.all(np.abs(rec.B_hat - rec.B_hat[0]) <= 0.8 * np.abs(rec.B_hat[0]) + 1e-12)     # the box
    frozen = run_sampled(Scenario.from_flat(dict(PLUGIN, **keys, **{"controller.adapt": False})))
    np.testing.assert_array_equal(frozen.B_hat[-1], frozen.B_hat[0])                       # adapt off: B_0 held


def _adaptive(law, **keys):
    sc = Scenario.from_flat(dict(PLUGIN, **{"controller.law": law, "pointmass.error": 0.3}, **keys))
    return sc, system_of(sc).build(sc).controller


@pytest.mark.parametrize("law, key, value", [("adaptive_indi", "controller.lms_gain", 0.5),
                                             ("rls_indi", "controller.rls_indi_forgetting", 0.99)])
def test_the_adaptive_indis_recover_the_effectiveness_from_increments_that_obey_it(law, key, value):
    """Fed increments with omega_ddot_f = B u_dot_f exactly and persistently exciting, either estimator (the
    normalised LMS, mu in (0, 2); least squares forgetting its prior) comes to the true B, inside the box; an
    entry the structure leaves out (B_0's zeros) never moves."""
    sc, ctrl = _adaptive(law, **{key: value})
    B_0 = ctrl.B_0[0]
    B_true = B_0 * np.array([[1.5, 1.0, 1.0], [1.0, 0.6, 1.0], [1.0, 1.0, 1.2]])     # inside the 80 % box
    rng = np.random.default_rng(4)
    B = ctrl.B_hat.copy()
    for _ in range(2000):
        du = rng.standard_normal((1, 3)) * 20.0
        B = ctrl._learn(B, du, du @ B_true.T, np.ones(1, dtype=bool))
    np.testing.assert_allclose(B[0], B_true, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(B[0][B_0 == 0], 0.0)


@pytest.mark.parametrize("law", ["adaptive_indi", "rls_indi"])
def test_an_axis_the_structure_fixes_whole_stays_at_the_known_model_while_the_others_learn(law):
    """A row of B with no free entry (a plug-in's axis whose effectiveness is known) has nothing to fit: it
    stays B_0's, and the least squares' zero covariance there is neither divided by nor scaled."""
    sc, ctrl = _adaptive(law)
    ctrl.B_mask = ctrl.B_mask.copy()
    ctrl.B_mask[0, 0, :] = False
    if law == "rls_indi":
        ctrl._restart_fit()
    B_0 = ctrl.B_0[0]
    B_true = 1.3 * B_0
    rng = np.random.default_rng(6)
    B = ctrl.B_hat.copy()
    for _ in range(500):
        du = rng.standard_normal((1, 3)) * 20.0
        B = ctrl._learn(B, du, du @ B_true.T, np.ones(1, dtype=bool))
    np.testing.assert_array_equal(B[0, 0], B_0[0])
    assert np.all(np.abs(B[0, 1:] - B_true[1:]) < np.abs(B_0[1:] - B_true[1:]) + 1e-12)
    assert not np.array_equal(B[0, 1:], B_0[1:])


@pytest.mark.parametrize("law", ["adaptive_indi", "rls_indi"])
def test_a_free_entry_whose_known_value_is_zero_can_learn_the_coupling_the_known_model_lacks(law):
    """A structure that leaves an entry free where B_0 is 0 (a coupling the known model does not have): its
    box takes the row's largest abs(B_0), so the estimator can find the coupling (a zero-width box would hold
    it at 0), while the nonzero entries keep their sign-preserving box."""
    from smrac_ros.systems.class_laws import ClassAdaptiveIndi, ClassRlsIndi
    sc, built = _adaptive(law)
    B_0 = built.B_0[0]
    assert B_0[0, 1] == 0.0
    mask = B_0 != 0
    mask[0, 1] = True                                   # x's force from the y input: free, known as 0
    from support.pointmass_system import build
    smrac = build(sc).controller.smrac
    smrac.B_mask = mask
    cls, keys = {"adaptive_indi": (ClassAdaptiveIndi, {"gain": 0.5}),
                 "rls_indi": (ClassRlsIndi, {"forgetting": 0.99})}[law]
    ctrl = cls(smrac, sc.dt_ns * 1e-9, **keys)
    B_true = B_0.copy()
    B_true[0, 1] = 0.3 * B_0[0, 0]                       # within the row's box
    rng = np.random.default_rng(8)
    B = ctrl.B_hat.copy()
    for _ in range(2000):
        du = rng.standard_normal((1, 3)) * 20.0
        B = ctrl._learn(B, du, du @ B_true.T, np.ones(1, dtype=bool))
    B = np.minimum(np.maximum(B, ctrl.B_lo), ctrl.B_hi)                 # the box step_rows applies
    np.testing.assert_allclose(B[0], B_true, rtol=1e-6, atol=1e-9 * abs(B_0[0, 0]))
    np.testing.assert_array_equal(ctrl.B_hi[0][B_0 != 0] - B_0[B_0 != 0], 0.8 * np.abs(B_0[B_0 != 0]))


@pytest.mark.parametrize("law", ["adaptive_indi", "rls_indi"])
def test_an_adaptive_indi_with_adaptation_off_is_indi_step_for_step_and_with_it_stays_in_its_box(law):
    keys = {"pointmass.wind_n": [3.0, -2.0, 1.0], "sensors.noise_omega": [0.02], "sensors.seed": 2}
    runs = {name: run_sampled(_adaptive(name, **keys, **over)[0]) for name, over in (
        ("indi", {}), (law, {"controller.adapt": False}))}
    for key in ("x", "u", "B_hat"):
        np.testing.assert_array_equal(getattr(runs[law], key), getattr(runs["indi"], key))
    rec = run_sampled(_adaptive(law, **keys)[0])
    assert rec.meta["status"] == "ok"
    assert not np.array_equal(rec.B_hat[-1], rec.B_hat[0])                              # it learned something
    assert np.all(np.abs(rec.B_hat - rec.B_hat[0]) <= 0.8 * np.abs(rec.B_hat[0]) + 1e-12)     # the box


def test_the_synchronised_increments_obey_the_effectiveness_in_open_loop():
    """A double integrator omega' = B u driven by white noise through the law's own filters: the least squares
    on the increments (rls_indi, no forgetting) comes within 10 % of B. With the positions one sample out of
    step (the command instead of the input that acted) B_hat falls to the floor of its box: the test holds the
    filters' synchronisation."""
    sc, law = _adaptive("rls_indi", **{"controller.rls_indi_forgetting": 1.0, "controller.rls_box_fraction": 0.99,
                                       "controller.rls_indi_filter_rad_s": 0.0})       # INDI's own pair
    B_true = 1.2 * law.B_0[0]                                 # inside the box
    T = sc.dt_ns * 1e-9
    rng = np.random.default_rng(5)
    omega, u_last = np.zeros(3), np.zeros(3)
    for _ in range(3000):
        u = rng.standard_normal(3)
        law.omega_seen = omega[None].copy()
        law.step_rows(u[None], u_last[None])                  # the positions now: the input that just acted
        omega = omega + T * B_true @ u_last
        u_last = u
    np.testing.assert_allclose(np.diag(law.B_hat[0]), np.diag(B_true), rtol=0.1)


def test_the_lms_normalisation_follows_the_scenarios_narrower_input_limits():
    """eps is the free inputs' half ranges squared: built on the point mass's 50 N, it must follow the
    scenario's actuators.max / min of 5 N, which the law is told of, or the step is 100x too small."""
    from smrac_ros.systems.registry import system_of
    keys = dict(PLUGIN, **{"controller.law": "adaptive_indi"})
    wide = system_of(Scenario.from_flat(keys)).build(Scenario.from_flat(keys)).controller
    narrow_sc = Scenario.from_flat(dict(keys, **{"actuators.max": [5.0], "actuators.min": [-5.0]}))
    narrow = system_of(narrow_sc).build(narrow_sc).controller
    free = narrow.B_mask[0].sum(axis=1)
    np.testing.assert_allclose(wide.eps[0], free * 50.0 ** 2)
    np.testing.assert_allclose(narrow.eps[0], free * 5.0 ** 2)


def test_the_estimators_own_slower_filter_pair_removes_the_increments_bias_at_indis_fast_pair():
    """Behind a 20-rad/s actuator sampled at 100 Hz, INDI's 160-rad/s pair biases the increments' least squares
    low (its rate differentiates a held omega about half a sample behind the positions: about 0.75 of B); the
    estimator's own pair at 40 rad/s, fed the same samples, comes within 3 % of B."""
    T, lag, substeps = 0.01, 20.2, 20
    got = {}
    for bandwidth in (0.0, 40.0):
        sc, law = _adaptive("rls_indi", **{"scenario.control_rate_hz": 100.0, "controller.indi_filter_rad_s": 160.0,
                                           "controller.rls_indi_filter_rad_s": bandwidth,
                                           "controller.rls_indi_forgetting": 1.0, "controller.rls_box_fraction": 0.99})
        B_true = 1.2 * law.B_0[0]                              # inside the box
        rng = np.random.default_rng(7)
        omega, delta = np.zeros(3), np.zeros(3)
        for _ in range(3000):
            command = rng.standard_normal(3)
            law.omega_seen = omega[None].copy()
            law.step_rows(command[None], delta[None])          # the positions at t_k, as the loop samples them
            for _ in range(substeps):                          # the lagged actuator over the period, omega' = B delta
                nxt = command + (delta - command) * math.exp(-lag * T / substeps)
                omega = omega + T / substeps * B_true @ (0.5 * (delta + nxt))
                delta = nxt
        got[bandwidth] = np.diag(law.B_hat[0]) / np.diag(B_true)
    assert np.all(got[0.0] < 0.85), got
    np.testing.assert_allclose(got[40.0], 1.0, atol=0.03)


@pytest.mark.parametrize("law", ["incremental_smrac", "adaptive_indi", "rls_indi"])
def test_a_reset_of_a_law_of_several_members_restarts_each_as_its_own_law_as_built(law):
    """``reset_estimates`` on a stacked law (three members, each its own known model) forgets what every member
    learned: from then on it flies as a newly stacked law of the same members does, step for step (their
    actuators read where the new law's start, on its first command)."""
    from smrac_ros.systems.class_laws import stack
    scs = [Scenario.from_flat(dict(PLUGIN, **{"controller.law": law, "pointmass.error": e})) for e in (0.1, 0.3, 0.5)]
    system = system_of(scs[0])

    def new_law():
        return stack([system.build(sc).controller for sc in scs])

    rng = np.random.default_rng(7)
    signals = [rng.normal(size=(6, 3, 3)) for _ in range(120)]      # sigma, omega, sigma_r, omega_r, omega_r_dot, positions

    def fly(controller, steps):
        out = []
        for k, (sigma, omega, sigma_r, omega_r, omega_r_dot, positions) in enumerate(steps):
            u = controller.command_rows(sigma, omega, None, sigma_r, omega_r, omega_r_dot)
            controller.step_rows(u, u if k == 0 else positions)
            out.append((u, controller.A_hat.copy(), controller.B_hat.copy()))
        return out

    flown = new_law()
    fly(flown, signals[:80])
    B_learned = flown.B_hat.copy()
    flown.reset_estimates()
    np.testing.assert_array_equal(flown.B_hat, flown.B_0)
    fresh = new_law()
    after, expected = fly(flown, signals[80:]), fly(fresh, signals[80:])
    assert not np.array_equal(B_learned, flown.B_0)                  # there was something to forget
    assert len({tuple(B.ravel()) for B in fresh.B_0}) == 3              # and each member has a model of its own
    for got, want in zip(after, expected):
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)
