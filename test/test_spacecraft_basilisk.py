"""Basilisk as the spacecraft's plant and as the source of its baselines: its hub equals our RK4 of
the same class step for step (so the class holds exactly on it), its mrpFeedback is the documented
law, and without the package the rest still works and the backend names what is missing."""
import builtins
import math

import numpy as np
import pytest

from smrac_ros.scenario import Scenario, shipped_config
from smrac_ros.spacecraft import model as scm
from smrac_ros.spacecraft import mrp
from smrac_ros.spacecraft.plant import SpacecraftPlant
from smrac_ros.spacecraft.reference import AttitudeSample
from smrac_ros.spacecraft.simulate import metrics, run

from smrac_ros.spacecraft.basilisk import BasiliskBaseline, BasiliskMissing, BasiliskPlant

I_FULL = np.array([[900.0, 12.0, -25.0], [12.0, 800.0, 30.0], [-25.0, 30.0, 600.0]])
SHORT = {"scenario.duration": 60.0}          # the initial error and half the slew


def test_basilisks_hub_is_our_rk4_of_the_class_step_for_step():
    """A full inertia, a disturbance and a varying torque through a tumble past 180 deg (a set
    switch): Basilisk's Spacecraft and SpacecraftPlant agree to round-off over 2,000 periods."""
    truth = scm.SpacecraftParams(I_FULL, np.full(3, 5.0))
    x0, d = [0.3, -0.5, 0.6, 0.01, 0.03, -0.02], np.array([0.25, -0.25, 0.1])
    ours, theirs = SpacecraftPlant(truth, x0, d, 2), BasiliskPlant(truth, x0, d, 0.1, 2)
    switches, before = 0, ours.x[0:3].copy()
    for k in range(2000):
        u = np.array([math.sin(0.01 * k), 0.5 * math.cos(0.02 * k), -0.3]) * 0.5
        a, b = ours.step(u, 0.1), theirs.step(u, 0.1)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12, err_msg=f"period {k}")
        switches += np.linalg.norm(a[0:3] - before) > 0.5
        before = a[0:3].copy()
    assert switches >= 1


def test_basilisks_wheels_are_our_rk4_of_the_class_through_their_torque_and_speed_limits():
    """Three balanced wheels (a tilted set, a full inertia) driven past their 0.2 N m and a 300 rpm
    speed limit: Basilisk's ReactionWheelStateEffector and SpacecraftPlant agree to round-off in the
    hub's state and the wheel speeds, the speed limit is reached and never passed by more than one
    period's spin-up."""
    G_s = np.linalg.qr(np.array([[1.0, 0.2, 0.1], [0.1, 1.0, -0.2], [0.2, -0.1, 1.0]]))[0]
    wheels = scm.Wheels(G_s, 0.1, 0.2, 300.0 * 2 * math.pi / 60)
    truth = scm.SpacecraftParams(I_FULL, np.full(3, 1.0), wheels)
    x0, d, W0 = [0.1, -0.2, 0.3, 0.001, 0.002, -0.001], np.array([0.02, -0.01, 0.01]), [10.0, -20.0, 5.0]
    ours, theirs = SpacecraftPlant(truth, x0, d, 2, W0), BasiliskPlant(truth, x0, d, 0.1, 2, W0)
    at_limit = torque_limited = 0
    for k in range(1500):
        u = np.array([0.3 * math.sin(0.004 * k), -0.25, 0.1 * math.cos(0.01 * k)])
        a, b = ours.step(u, 0.1), theirs.step(u, 0.1)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12, err_msg=f"period {k}")
        np.testing.assert_allclose(theirs.eta, ours.eta, rtol=1e-12, atol=1e-9, err_msg=f"period {k}")
        np.testing.assert_array_equal(theirs.applied, ours.applied)
        at_limit += np.any(np.abs(ours.eta) >= wheels.speed_max)
        torque_limited += np.any(np.abs(ours.motor_torque) == wheels.torque_max)
        assert np.all(np.abs(ours.eta) <= wheels.speed_max + 0.1 * wheels.torque_max / wheels.J_s * 1.01)
    assert at_limit > 100 and torque_limited > 100


def test_the_shipped_disturbed_case_flies_the_same_on_basilisk_and_on_our_plant():
    sc = Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), SHORT)
    on_basilisk, on_ours = run(sc), run(Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"),
                                                           dict(SHORT, **{"plant.backend": "structured"})))
    assert on_basilisk.meta["status"] == on_ours.meta["status"] == "ok"
    np.testing.assert_allclose(on_basilisk.x, on_ours.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(on_basilisk.u, on_ours.u, rtol=0, atol=1e-9)


def test_mrp_feedback_without_its_integral_is_its_documented_law():
    """Ki off: L_r = -K sigma_BR - P delta_omega + I (omega_r' - omega x omega_r) + omega_r x I omega
    (delta_omega = omega_BN - omega_RN in B; Basilisk's mrpFeedback documentation, its default
    controlLawType 0, no known torque), with the guidance of attTrackingError in B components."""
    known = scm.SpacecraftParams(np.diag([900.0, 800.0, 600.0]), np.full(3, 100.0))
    law = BasiliskBaseline("mrp_feedback", known, 0.1, K=3.5, P=30.0, Ki=-1.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        s_B, s_R = rng.uniform(-0.4, 0.4, 3), rng.uniform(-0.4, 0.4, 3)
        w, w_r, w_r_dot = rng.normal(size=3) * 0.02, rng.normal(size=3) * 0.01, rng.normal(size=3) * 1e-3
        u = law.command(np.concatenate([s_B, w]), None, AttitudeSample(0.0, s_R, w_r, w_r_dot))
        BR = mrp.dcm(s_B) @ mrp.dcm(s_R).T
        sigma_BR = mrp.from_dcm(BR)
        w_r_B, w_r_dot_B = BR @ w_r, BR @ w_r_dot
        dw = w - w_r_B
        I = known.inertia
        want = (-3.5 * sigma_BR - 30.0 * dw + I @ (w_r_dot_B - np.cross(w, w_r_B))
                + np.cross(w_r_B, I @ w))
        np.testing.assert_allclose(u, want, rtol=1e-9, atol=1e-12)


def test_wheel_aware_mrp_feedback_adds_the_wheels_momentum_to_its_gyroscopic_term():
    """Given the wheels' configuration and speeds, mrpFeedback's omega_r x I omega becomes
    omega_r x (I omega + G_s h_s), h_s = J_s (G_s^T omega + Omega) (Basilisk's mrpFeedback documentation)."""
    wheels = scm.Wheels(np.eye(3), 0.1, 0.2, 600.0)
    known = scm.SpacecraftParams(np.diag([900.0, 800.0, 600.0]), np.full(3, 100.0), wheels)
    law = BasiliskBaseline("mrp_feedback", known, 0.1, K=3.5, P=30.0, Ki=-1.0)
    rng = np.random.default_rng(4)
    for _ in range(20):
        s_B, s_R = rng.uniform(-0.4, 0.4, 3), rng.uniform(-0.4, 0.4, 3)
        w, w_r, w_r_dot = rng.normal(size=3) * 0.02, rng.normal(size=3) * 0.01, rng.normal(size=3) * 1e-3
        Omega = rng.uniform(-300.0, 300.0, 3)
        u = law.command(np.concatenate([s_B, w]), Omega, AttitudeSample(0.0, s_R, w_r, w_r_dot))
        BR = mrp.dcm(s_B) @ mrp.dcm(s_R).T
        sigma_BR = mrp.from_dcm(BR)
        w_r_B, w_r_dot_B = BR @ w_r, BR @ w_r_dot
        I = known.inertia
        h_s = 0.1 * (wheels.G_s.T @ w + Omega)
        want = (-3.5 * sigma_BR - 30.0 * (w - w_r_B) + I @ (w_r_dot_B - np.cross(w, w_r_B))
                + np.cross(w_r_B, I @ w + wheels.G_s @ h_s))
        np.testing.assert_allclose(u, np.clip(want, -0.2, 0.2), rtol=1e-9, atol=1e-12)


def test_without_basilisk_the_backend_names_the_package_and_the_rest_flies(monkeypatch):
    real_import = builtins.__import__

    def no_basilisk(name, *args, **kwargs):
        if name == "Basilisk" or name.startswith("Basilisk."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_basilisk)
    with pytest.raises(BasiliskMissing, match="needs the Python package 'bsk'"):
        run(Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), SHORT))
    rec = run(Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), dict(SHORT, **{"plant.backend": "structured"})))
    assert metrics(rec)["status"] == "ok"


# the reference starts at 177 deg and the craft 8 deg further, past 180: they start in opposite MRP sets;
# the frame then turns past 180 deg again during the tracking
SWITCH = {"spacecraft.sigma_start": [0.0, 0.0, 0.98], "initial_errors.attitude_deg": [0.0, 0.0, 8.0],
          "spacecraft.sigma_target": [0.5, 0.5, 0.5], "spacecraft.track_rate_dps": [0.3, 0.3, 0.3],
          "scenario.duration": 400.0}


def test_across_the_shadow_set_on_basilisk_the_law_keeps_tracking(monkeypatch):
    """The craft and its reference in opposite MRP sets, and a switch of each later: the law, taking
    the measured sigma in the set nearest sigma_r, tracks through both. The same law differencing
    the MRPs as they come (s = sigma - sigma_r across sets) loses control."""
    sc = Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"), SWITCH)
    rec = run(sc)
    m = metrics(rec)
    assert np.dot(rec.x[0, 0:3], rec.ref[0, 0:3]) < 0                       # opposite sets at t = 0
    jumps = lambda s: int((np.linalg.norm(np.diff(s, axis=0), axis=1) > 0.5).sum())     # sigma -> shadow  # noqa: E731
    assert jumps(rec.ref[:, 0:3]) >= 1 and jumps(rec.x[:, 0:3]) >= 1
    assert m["status"] == "ok" and m["final_error_deg"] <= 0.05, m
    monkeypatch.setattr(mrp, "nearest_set", lambda sigma, sigma_ref: np.asarray(sigma, dtype=float))
    assert metrics(run(sc))["status"] == "diverged"
