"""The spacecraft as a member of the class: MRP kinematics, the structured model against the rigid
body's equations, the reference's consistency across a shadow-set switch, the plant, and SMRAC
flying it (with exact parameters the error follows A_m; adaptation removes the disturbance's offset)."""
import math

import numpy as np
import pytest

from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.spacecraft import model as scm
from smrac_ros.spacecraft import mrp
from smrac_ros.spacecraft.plant import SpacecraftPlant
from smrac_ros.spacecraft.reference import SlewAndTrack
from smrac_ros.spacecraft.simulate import build, metrics, run

RNG = np.random.default_rng(22)
I_FULL = np.array([[900.0, 12.0, -25.0], [12.0, 800.0, 30.0], [-25.0, 30.0, 600.0]])


def _random_sigmas(n=200):
    v = RNG.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None] * RNG.uniform(0.0, 1.0, (n, 1))


def test_mrp_dcm_round_trip_shadow_and_inverse_kinematics():
    for s in _random_sigmas():
        C = mrp.dcm(s)
        np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-13)
        assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(mrp.from_dcm(C), s, atol=1e-12)
        if np.linalg.norm(s) > 1e-3:
            np.testing.assert_allclose(mrp.dcm(mrp.shadow(s)), C, atol=1e-12)      # the same attitude
        np.testing.assert_allclose(mrp.J_inv(s) @ mrp.J(s), np.eye(3), atol=1e-12)
        r = _random_sigmas(1)[0]
        # the MRP subtraction is the DCM product's attitude, in the short set
        np.testing.assert_allclose(mrp.relative(s, r), mrp.from_dcm(mrp.dcm(s) @ mrp.dcm(r).T), atol=1e-10)


def test_mrp_kinematics_are_the_dcm_kinematics_and_j_dot_its_derivative():
    """[BN]' = -[omega x][BN] integrated through sigma' = J(sigma) omega, and J' by differences."""
    for s in _random_sigmas(20):
        w, h = RNG.normal(size=3) * 0.1, 1e-6
        sd = mrp.J(s) @ w
        C_dot = (mrp.dcm(s + h * sd) - mrp.dcm(s - h * sd)) / (2 * h)
        np.testing.assert_allclose(C_dot, -mrp.tilde(w) @ mrp.dcm(s), atol=1e-8)
        J_dot_fd = (mrp.J(s + h * sd) - mrp.J(s - h * sd)) / (2 * h)
        np.testing.assert_allclose(mrp.J_dot(s, sd), J_dot_fd, atol=1e-9)


def test_the_structured_model_is_the_rigid_bodys_equations():
    """A g(omega) + B u = I^-1 (-omega x I omega + u + d) for a full inertia (products of inertia),
    with d in A's constant column; with wheels, H carries their gyroscopic term."""
    A, B = scm.a_matrix(I_FULL, [0.25, -0.25, 0.1]), scm.b_matrix(I_FULL)
    wheels = scm.Wheels(np.eye(3), 0.1)
    Aw, Bw = scm.a_matrix(I_FULL, [0.25, -0.25, 0.1], wheels), scm.b_matrix(I_FULL, wheels)
    for _ in range(100):
        w, u, W = RNG.normal(size=3) * 0.05, RNG.normal(size=3), RNG.normal(size=3) * 200.0
        truth = scm.omega_dot(I_FULL, w, u, np.array([0.25, -0.25, 0.1]))
        np.testing.assert_allclose(A @ scm.regressor(w) + B @ u, truth, rtol=1e-12, atol=1e-16)
        truth_w = scm.omega_dot(I_FULL, w, u, np.array([0.25, -0.25, 0.1]), wheels, W)
        np.testing.assert_allclose(Aw @ scm.regressor(w) + Bw @ u + scm.wheel_H(I_FULL, wheels, w, W), truth_w,
                                   rtol=1e-12, atol=1e-16)


def test_perturbed_inertias_are_rigid_bodies_with_products_of_inertia():
    I_nom = np.diag([900.0, 800.0, 600.0])
    draws = [scm.perturbed_inertia(I_nom, 0.3, seed) for seed in range(50)]
    assert all(scm.is_physical_inertia(I) for I in draws)
    moments = np.array([np.linalg.eigvalsh(I) for I in draws])
    assert moments.min() >= 0.7 * 600 - 1e-9 and moments.max() <= 1.3 * 900 + 1e-9
    assert max(np.abs(I - np.diag(np.diag(I))).max() for I in draws) > 10.0      # products appear
    np.testing.assert_array_equal(scm.perturbed_inertia(I_nom, 0.3, 7), scm.perturbed_inertia(I_nom, 0.3, 7))
    np.testing.assert_array_equal(scm.perturbed_inertia(I_nom, 0.0, 7), I_nom)


def test_the_reference_is_consistent_and_passes_180_deg_in_the_short_set():
    """sigma_r' = J(sigma_r) omega_r and omega_r' by differences (away from the switch); |sigma_r| <= 1;
    the slew ends at the target at rest; across the switch the attitude is continuous."""
    ref = SlewAndTrack([0.1, 0.2, -0.3], [-0.3, 0.4, 0.2], 10.0, 120.0, np.radians([0.5, -0.3, 0.8]), 200.0, 30.0)
    np.testing.assert_allclose(ref.sample(150.0).sigma_r, [-0.3, 0.4, 0.2], atol=1e-12)
    assert np.abs(ref.sample(150.0).omega_r).max() == 0.0
    h, switches, prev = 1e-4, 0, None
    for t in np.arange(0.0, 1200.0, 3.7):
        a, b, m = ref.sample(t - h), ref.sample(t + h), ref.sample(t)
        assert np.linalg.norm(m.sigma_r) <= 1.0 + 1e-12
        if prev is not None and np.linalg.norm(m.sigma_r - prev.sigma_r) > 0.5:     # a set switch in between
            switches += 1
            lo, hi = prev.t, t
            for _ in range(60):                       # bisect to the switch
                mid = 0.5 * (lo + hi)
                if np.linalg.norm(ref.sample(mid).sigma_r - prev.sigma_r) > 0.5:
                    hi = mid
                else:
                    lo = mid
            before, after = ref.sample(lo).sigma_r, ref.sample(hi).sigma_r
            assert np.linalg.norm(before) == pytest.approx(1.0, abs=1e-6) and np.dot(before, after) < 0
            assert math.degrees(mrp.error_angle(before, after)) < 1e-6
        prev = m
        if abs(np.linalg.norm(m.sigma_r) - 1.0) > 1e-3:
            np.testing.assert_allclose((b.sigma_r - a.sigma_r) / (2 * h), mrp.J(m.sigma_r) @ m.omega_r, atol=1e-8)
            np.testing.assert_allclose((b.omega_r - a.omega_r) / (2 * h), m.omega_r_dot, atol=1e-8)
    assert switches >= 1                                         # the long track passes 180 deg


def test_our_plant_switches_sets_and_conserves_momentum_without_torque():
    """Torque-free tumbling: |I omega| in N is constant (RK4 to 1e-9 relative), kinetic energy too,
    and sigma stays in the short set."""
    p = SpacecraftPlant(scm.SpacecraftParams(I_FULL, np.full(3, 1.0)), [0.5, -0.6, 0.4, 0.05, -0.02, 0.08], np.zeros(3), 4)
    H0 = mrp.dcm(p.x[0:3]).T @ (I_FULL @ p.x[3:6])
    T0 = p.x[3:6] @ I_FULL @ p.x[3:6]
    for _ in range(1000):
        x = p.step(np.zeros(3), 0.1)
        assert np.linalg.norm(x[0:3]) <= 1.0
    np.testing.assert_allclose(mrp.dcm(x[0:3]).T @ (I_FULL @ x[3:6]), H0, rtol=1e-9, atol=1e-12)
    assert x[3:6] @ I_FULL @ x[3:6] == pytest.approx(T0, rel=1e-9)


SPACECRAFT = {"system.name": "spacecraft", "scenario.duration": 300.0, "scenario.control_rate_hz": 10.0,
              "scenario.plant_substeps": 1, "controller.Am_diag": [-0.1] * 3, "controller.lam": 0.1,
              "controller.Gamma1_diag": [0.01] * 3, "controller.Gamma2_diag": [1e-6] * 3,
              "spacecraft.track_start_s": 150.0}


def _y_against_reference_model(rate_hz):
    """max |y(t_k) - e^(A_m t_k) y(0)| / |y(0)| of an exact-parameter run at ``rate_hz``."""
    sc = Scenario.from_flat(dict(SPACECRAFT, **{"perturbation.fraction": 0.0, "controller.adapt": False,
                                                "initial_errors.attitude_deg": [2.0, -1.0, 1.5],
                                                "spacecraft.torque_max_nm": [100.0] * 3, "scenario.duration": 30.0,
                                                "spacecraft.slew_start_s": 5.0, "scenario.control_rate_hz": rate_hz}))
    o, rec = build(sc), run(sc)
    ys = np.array([o.controller.smrac.signals(mrp.nearest_set(x[0:3], r[0:3]), x[3:6], np.zeros(0),
                                              r[0:3], r[3:6], r[6:9]).y for x, r in zip(rec.x, rec.ref)])
    want = ys[0][None, :] * np.exp(-0.1 * rec.t)[:, None]
    return np.abs(ys - want).max() / np.abs(ys[0]).max()


def test_with_exact_parameters_the_error_follows_the_reference_model():
    """Known inertia, no disturbance, adaptation off: y(t) = e^(A_m t) y(0) (Eq. 10) up to the
    sampling, whose error falls with the period (the law holds u over it, through the slew)."""
    coarse, fine = _y_against_reference_model(10.0), _y_against_reference_model(100.0)
    assert coarse < 1e-2 and fine < 1e-3 and fine < 0.2 * coarse, (coarse, fine)


def test_adaptation_removes_the_disturbances_offset_that_inversion_keeps():
    """30 % inertia error and Basilisk's example torque: SMRAC (A's constant column learns I^-1 d)
    ends within 0.05 deg; the same law with adaptation off keeps an offset of degrees."""
    over = dict(SPACECRAFT, **{"spacecraft.disturbance_nm": [0.25, -0.25, 0.1], "perturbation.fraction": 0.3,
                               "initial_errors.attitude_deg": [5.0, -5.0, 5.0]})
    adaptive = metrics(run(Scenario.from_flat(over)))
    fixed = metrics(run(Scenario.from_flat(dict(over, **{"controller.adapt": False}))))
    assert adaptive["status"] == fixed["status"] == "ok"
    assert adaptive["final_error_deg"] <= 0.05 and fixed["final_error_deg"] >= 1.0, (adaptive, fixed)


def test_spacecraft_keys_are_checked_by_name():
    with pytest.raises(ScenarioError, match="controller.law: 'mrp_feedback' is no law of system aircraft; it flies smrac"):
        Scenario.from_flat({"controller.law": "mrp_feedback"})
    with pytest.raises(ScenarioError, match="plant.backend: 'basilisk' is no plant of system aircraft; it flies "
                                            "structured, jsbsim"):
        Scenario.from_flat({"plant.backend": "basilisk"})
    with pytest.raises(ScenarioError, match="plant.backend: 'jsbsim' is no plant of system spacecraft"):
        Scenario.from_flat({"system.name": "spacecraft", "plant.backend": "jsbsim"})
    # the other system's own keys: refused by name, naming the system that does not read them
    with pytest.raises(ScenarioError, match="^maneuver.load_factor: system spacecraft does not read this key"):
        Scenario.from_flat({"system.name": "spacecraft", "maneuver.load_factor": 5.0})
    with pytest.raises(ScenarioError, match="^controller.mrp_K: system aircraft does not read this key"):
        Scenario.from_flat({"controller.mrp_K": 1.0})
    with pytest.raises(ScenarioError, match="spacecraft.inertia: .* is not a rigid body"):
        build(Scenario.from_flat({"system.name": "spacecraft", "spacecraft.inertia": [900, 0, 0, 0, 100, 0, 0, 0, 100]}))
    with pytest.raises(ScenarioError, match="spacecraft.track_start_s: 50.0 s is inside the slew"):
        Scenario.from_flat({"system.name": "spacecraft", "spacecraft.track_start_s": 50.0})


def test_a_flight_starts_from_the_estimates_a_former_one_saved_and_a_bad_file_is_named(tmp_path):
    """controller.initial_estimates_file for the spacecraft: the estimates start where ~/save_estimates left
    them (the run is another run), and a file of the wrong shape is refused naming the key."""
    from smrac_ros.systems.estimates import save_estimates
    base = {"scenario.duration": 30.0, "plant.backend": "structured"}
    first = run(Scenario.from_yaml("config/spacecraft_disturbed.yaml", base))
    path = save_estimates(tmp_path / "learned.yaml", first.A_hat[-1], first.B_hat[-1], scenario="first")
    again = run(Scenario.from_yaml("config/spacecraft_disturbed.yaml", dict(base, **{"controller.initial_estimates_file": str(path)})))
    np.testing.assert_array_equal(again.A_hat[0], first.A_hat[-1])
    np.testing.assert_array_equal(again.B_hat[0], first.B_hat[-1])
    assert not np.array_equal(again.u, first.u)
    bad = save_estimates(tmp_path / "bad.yaml", first.A_hat[-1][:, :2], first.B_hat[-1])
    with pytest.raises(ScenarioError, match="controller.initial_estimates_file: .*A_hat must be 3 x"):
        run(Scenario.from_yaml("config/spacecraft_disturbed.yaml", dict(base, **{"controller.initial_estimates_file": str(bad)})))
    with pytest.raises(ScenarioError, match="controller.initial_estimates_file: controller.law mrp_feedback does not start from saved"):
        run(Scenario.from_yaml("config/spacecraft_disturbed.yaml", dict(base, **{"controller.initial_estimates_file": str(path),
                                                                                "controller.law": "mrp_feedback"})))
