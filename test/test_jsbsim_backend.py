"""JSBSim's F-16 as a plant backend: the derived file, the bypass, trim, identification, the plant."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smrac_ros.aircraft import identify as I
from smrac_ros.aircraft import jsbsim_f16 as J
from smrac_ros.aircraft.jsbsim_plant import JSBSimPlant
from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled
from smrac_ros.tools import run_all
from smrac_ros.tools.mcap_run import record_from_mcap

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def level():
    return I.identified(5000.0, 900.0)


def test_the_derived_file_keeps_aerodynamics_mass_and_engine_of_the_installed_one():
    installed = (J.installed_root() / "aircraft" / "f16" / "f16.xml").read_text()
    root = J.direct_model()
    derived = (root / "aircraft" / J.MODEL / f"{J.MODEL}.xml").read_text()
    a, b = J.section_texts(installed), J.section_texts(derived)
    assert set(a) == set(J.UNTOUCHED_SECTIONS) and a == b
    # nothing of f16.xml is in the repository: the derived copy lives in the cache, which git ignores
    # when it falls inside the checkout (CI runs with HOME set to it)
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True).stdout.splitlines()
    assert not [f for f in tracked if "f16" in f and f.endswith(".xml")]
    if REPO in root.resolve().parents:
        assert subprocess.run(["git", "check-ignore", "-q", str(root)], cwd=REPO).returncode == 0


def test_written_surfaces_reach_the_aerodynamics_and_stay_within_the_stock_ranges():
    fdm = J.new_fdm(0.01)
    trim = I.trim_level(fdm, 5000.0, 900.0)
    for cmd in ((0.05, 0.0, trim.elevator), (0.0, 0.05, trim.elevator), (0.0, 0.0, trim.elevator + 0.05), (1.0, -1.0, 1.0)):
        I._set_state(fdm, 5000.0, 900.0, trim.alpha)
        I._set_controls(fdm, *cmd, trim.throttle)
        fdm.run()                                       # the stock FCS would overwrite these here
        got = [fdm[f"fcs/{s}-pos-rad"] for s in J.SURFACES]
        want = [min(max(c, -J.STOCK_RANGE[s]), J.STOCK_RANGE[s]) for c, s in zip(cmd, J.SURFACES)]
        assert got == pytest.approx(want, abs=1e-12)
    # signs of the F-16 (and our Set B): +aileron -> +p', +rudder -> -r', +elevator (TED) -> -q'
    base = I._rates(fdm, trim)
    assert I._rates(fdm, trim, aileron=0.02)[0] > base[0]
    assert I._rates(fdm, trim, rudder=0.02)[2] < base[2]
    assert I._rates(fdm, trim, elevator=0.02)[1] < base[1]


def test_our_level_trim_is_jsbsims_own_and_refuses_what_cannot_be_flown():
    fdm = J.new_fdm(0.01)
    t = I.trim_level(fdm, 5000.0, 900.0)
    assert max(map(abs, t.residual)) < I.TRIM_TOL
    # JSBSim's own level trim (do_trim(1)) of the installed, stock F-16 at the same condition (its
    # trim drives the stock elevator channel; the aerodynamics are the same)
    import jsbsim
    ref = jsbsim.FGFDMExec(None)
    ref.set_debug_level(0)
    assert ref.load_model("f16")
    ref["propulsion/fuel_freeze"] = 1
    ref["gear/gear-cmd-norm"] = 0.0
    ref["gear/gear-pos-norm"] = 0.0
    I._set_state(ref, 5000.0, 900.0, 0.0)
    ref["fcs/throttle-cmd-norm"] = 0.5
    ref.run_ic()
    ref.get_propulsion().init_running(-1)
    ref.do_trim(1)
    assert math.degrees(t.alpha) == pytest.approx(math.degrees(ref["aero/alpha-rad"]), abs=0.02)
    assert t.throttle == pytest.approx(ref["fcs/throttle-cmd-norm"], abs=0.005)
    assert t.elevator == pytest.approx(ref["fcs/elevator-pos-rad"], abs=math.radians(0.05))
    # the 9-g turn at 5,000 ft is sustainable (about 90 % throttle), at 10,000 ft it is not
    thr, alpha = I.turn_throttle(fdm, 5000.0, 900.0, 9.0, t)
    assert 0.85 < thr < 0.95 and 8.0 < math.degrees(alpha) < 10.0
    with pytest.raises(I.TrimError, match="maneuver.load_factor 9 at flight.altitude_ft 10000.*cannot sustain"):
        I.turn_throttle(fdm, 10000.0, 900.0, 9.0, I.trim_level(fdm, 10000.0, 900.0))
    with pytest.raises(ScenarioError, match="flight.altitude_ft 10000.*cannot sustain"):
        build(Scenario.from_yaml(REPO / "config" / "f16_smrac.yaml", {"flight.altitude_ft": 10000.0}))
    with pytest.raises(ScenarioError, match=r"flight.altitude_ft 45000.*cannot be trimmed|flight.altitude_ft 45000"):
        build(Scenario.from_yaml(REPO / "config" / "f16_smrac.yaml",
                                 {"flight.altitude_ft": 45000.0, "flight.airspeed_fps": 320.0}))


def test_identified_derivatives_predict_jsbsims_response_to_a_small_combined_perturbation(level):
    """The central differences are a model: their linear prediction of p', q', r' for a new small
    state and surface offset matches JSBSim to second order."""
    P, trim = level.params, level.trim
    fdm = J.new_fdm(0.01)
    base = I._rates(fdm, trim)
    d = {"beta": math.radians(0.3), "p": 0.004, "q": 0.003, "r": -0.002, "aileron": 0.004, "rudder": -0.003,
         "elevator": 0.002}
    got = I._rates(fdm, trim, **d) - base
    pred = [P["lb"] * d["beta"] + P["lq"] * d["q"] + P["lr"] * d["r"] + P["lp"] * d["p"] + P["lda"] * d["aileron"]
            + P["ldr"] * d["rudder"],
            P["mbq"] * d["q"] + P["mde"] * d["elevator"],
            P["nb"] * d["beta"] + P["nq"] * d["q"] + P["nr"] * d["r"] + P["np"] * d["p"] + P["nda"] * d["aileron"]
            + P["ndr"] * d["rudder"]]
    np.testing.assert_allclose(got[:3], pred, rtol=0.05, atol=2e-3)
    assert level.tags["mad"].startswith("structural") and "central difference" in level.tags["lb"]
    assert P.alpha0 == trim.alpha and P.airspeed == 900.0


def test_the_plant_holds_trim_applies_the_disturbance_exactly_and_repeats_bit_for_bit(level):
    trim = level.trim
    x0 = np.array([0.0, trim.alpha, 0.0, 0.0, 0.0, 0.0, trim.alpha, 0.0])
    p = JSBSimPlant(trim, x0, np.zeros(3), 0.01, 4)
    for _ in range(200):
        p.step([0.0, 0.0, 0.0], 0.01)            # commands are deviations from the trim's surfaces
    assert abs(p.airspeed - 900.0) < 0.05 and np.abs(p.x[[0, 3, 4, 5, 7]]).max() < 1e-4
    for axis in range(3):                       # d enters as I d: JSBSim's omega' moves by exactly d
        d = np.zeros(3)
        d[axis] = 0.1
        a, b = JSBSimPlant(trim, x0, d, 0.01, 4), JSBSimPlant(trim, x0, np.zeros(3), 0.01, 4)
        a.fdm.run_ic()
        b.fdm.run_ic()
        diff = [a.fdm[f"accelerations/{c}dot-rad_sec2"] - b.fdm[f"accelerations/{c}dot-rad_sec2"] for c in "pqr"]
        np.testing.assert_allclose(diff, d, atol=1e-12)
    runs = []
    for _ in range(2):
        q = JSBSimPlant(trim, x0 + 0.01, np.radians([6.0, 6.0, 6.0]), 0.01, 4, 20.2, 2, np.radians([80, 120, 60]))
        runs.append(np.array([q.step([0.02 * math.sin(k / 10), -0.01, -0.01], 0.01) for k in range(100)]))
    np.testing.assert_array_equal(runs[0], runs[1])


def _attitude(name, **overrides):
    from smrac_ros.aircraft.report import errors_deg
    rec = run_sampled(Scenario.from_yaml(REPO / "config" / f"{name}.yaml", overrides))
    e = np.abs(errors_deg(rec)[:, :3]).max(axis=1)
    return rec.meta["status"], float(e.max()), float(e[rec.t >= rec.t[-1] - 2.0].max())


def test_f16_configs_meet_the_f16_targets():
    """f16_smrac (seed 1, the paper's regressor): no loss of control, max attitude error <= 8 deg,
    below 2 deg over the last 2 s, >= 1.5x better than no adaptation; f16_smrac_ideal likewise."""
    status, peak, last = _attitude("f16_smrac")
    assert status == "ok" and peak <= 8.0 and last < 2.0, (peak, last)
    status_na, peak_na, _ = _attitude("f16_smrac_no_adaptation")
    assert status_na == "ok" and peak_na >= 1.5 * peak, (peak_na, peak)
    status, peak, last = _attitude("f16_smrac_ideal")
    assert status == "ok" and peak <= 8.0 and last < 2.0, (peak, last)


def test_the_richer_pitch_regressor_meets_them_too():
    """controller.pitch_terms bias_hinges (the F-16's hinge slopes identified) on f16_smrac, against
    no adaptation with the same nominal model."""
    over = {"controller.pitch_terms": "bias_hinges"}
    status, peak, last = _attitude("f16_smrac", **over)
    _, peak_na, _ = _attitude("f16_smrac_no_adaptation", **over)
    assert status == "ok" and peak <= 8.0 and last < 2.0 and peak_na >= 1.5 * peak, (peak, last, peak_na)


def test_hinge_slopes_predict_jsbsims_pitch_acceleration_past_the_breakpoints(level):
    """The identified hinges are a model: q'(alpha) - q'(trim) at 3, 8 and 13 deg (points off the fit's
    sweep; trim controls, level) is predicted by m_alpha da + sum h_k max(0, alpha - alpha_k) within
    2 deg/s^2, where m_alpha alone is off by more than 10 deg/s^2 at 8 and 13 deg."""
    trim, P = level.trim, level.params
    bps = tuple(math.radians(a) for a in (0.0, 5.0, 10.0))
    h, tags = I.hinge_slopes(5000.0, 900.0, bps)
    assert set(h) == {"m_hinge_0", "m_hinge_5", "m_hinge_10"} and "least squares" in tags["m_hinge_5"]
    fdm = J.new_fdm(0.01)
    q0 = I._rates(fdm, trim)[1]
    for deg in (3.0, 8.0, 13.0):
        a = math.radians(deg)
        got = I._rates(fdm, trim, alpha=a - trim.alpha)[1] - q0
        linear = P["mba"] * (a - trim.alpha)
        hinged = linear + sum(h[f"m_hinge_{math.degrees(b):g}"] * max(0.0, a - b) for b in bps)
        assert abs(hinged - got) < math.radians(2.0), (deg, got, hinged)
        if deg > 5.0:
            assert abs(linear - got) > math.radians(10.0), (deg, got, linear)


def test_the_ros_stack_on_jsbsim_reproduces_the_in_process_run(tmp_path):
    """With the extra pitch terms too: /controller/estimates carries A_hat 3 x 14 (labelled), the reader follows."""
    out = tmp_path / "run"
    assert run_all.main(["--config", str(REPO / "config" / "f16_smrac.yaml"), "--output", str(out), "--in-process",
                         "--no-report", "-pscenario.duration:=2.0", "-pcontroller.pitch_terms:=bias_hinges"]) == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    assert sc["plant.backend"] == "jsbsim" and sc["controller.pitch_terms"] == "bias_hinges"
    sim = run_sampled(sc)
    rec = record_from_mcap(out / "run.mcap", sc)
    np.testing.assert_array_equal(rec.x, sim.x)
    np.testing.assert_array_equal(rec.u, sim.u)
    np.testing.assert_array_equal(rec.A_hat, sim.A_hat)
    assert rec.A_hat.shape[1:] == (3, 14) and np.ptp(rec.A_hat[:, 1, 10]) > 0      # the bias adapts


def test_a_jsbsim_scenario_is_refused_by_the_continuous_simulator_and_batched_instance_by_instance():
    """JSBSim's instances step one by one under the batched law (the class's batch engine), every law, each
    member the loop's to 1e-9."""
    from smrac_ros.aircraft.batched import run_batched
    from smrac_ros.aircraft.continuous import run_continuous
    sc = Scenario.from_yaml(REPO / "config" / "f16_smrac.yaml", {"scenario.duration": 0.5})
    with pytest.raises(ScenarioError, match="plant.backend: jsbsim"):
        run_continuous(sc)
    from smrac_ros.campaign.runner import how_members_run
    assert how_members_run(sc) == "batched, the plants one by one (system aircraft's JSBSimPlant has no batch form)"
    for law in ("smrac", "dynamic_inversion", "indi", "l1", "incremental_smrac"):
        members = [Scenario.from_yaml(REPO / "config" / "f16_smrac.yaml", {"scenario.duration": 1.0, "controller.law": law,
                                                                          "perturbation.seed": s, "sensors.seed": s,
                                                                          "controller.alpha_beta_loop": s == 2})
                   for s in (1, 2)]
        for res, sc in zip(run_batched(members), members):
            assert res.meta["engine"] == "batched"
            want = run_sampled(sc)
            for key in ("x", "eta", "u", "applied", "A_hat", "B_hat", "measured", "diagnostics"):
                np.testing.assert_allclose(getattr(res, key), getattr(want, key), rtol=1e-9, atol=1e-9,
                                           err_msg=f"{law} {key}")


def test_backend_defaults_put_the_f16_actuators_in_unless_the_scenario_sets_them():
    sc = Scenario.from_flat({"plant.backend": "jsbsim"})
    assert sc["actuators.bandwidth_rad_s"] == 20.2 and sc["actuators.rate_dps"] == [80.0, 120.0, 60.0]
    assert Scenario.from_flat({"plant.backend": "jsbsim", "actuators.bandwidth_rad_s": 0.0})["actuators.bandwidth_rad_s"] == 0.0
    assert Scenario.from_flat({})["actuators.bandwidth_rad_s"] == 0.0            # the structured default unchanged
    with pytest.raises(ScenarioError, match="plant.backend: 'xplane' is no plant of system aircraft; it flies "
                                            "structured, jsbsim"):
        Scenario.from_flat({"plant.backend": "xplane"})


def test_the_plant_nodes_diagnostics_read_either_backend():
    """/diagnostics of plant_node reads the plant's limits (a JSBSim plant has no structured params)."""
    from smrac_ros.ros.diagnostics import OK, WARN, plant_report
    from smrac_ros.systems import system_of
    for config in ("f16_smrac.yaml", "smrac_actuators.yaml"):
        sc = Scenario.from_yaml(REPO / "config" / config)
        system = system_of(sc)
        o = system.build(sc)
        level, _, values = plant_report(system, o.plant, o.x0, 0.0, 0, False)
        assert level == OK and values["steps"] == 0 and values["surfaces_rad"]
        o.own.plant.surfaces = np.array(o.own.plant.surface_max)
        assert plant_report(system, o.plant, o.x0, 0.0, 0, False)[0] == WARN


def test_run_all_in_separate_processes_flies_the_f16_as_the_in_process_simulator(tmp_path):
    """The three node processes on the jsbsim backend (each builds the F-16 itself), recorded."""
    import os
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "smrac_ros.tools.run_all", "--config", str(REPO / "config" / "f16_smrac.yaml"),
                        "--output", str(out), "--no-report", "-pscenario.duration:=3.0"], cwd=REPO, env=dict(os.environ),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    sc = Scenario.from_yaml(out / "scenario.yaml")
    rec = record_from_mcap(out / "run.mcap", sc)
    sim = run_sampled(sc)
    np.testing.assert_array_equal(rec.x, sim.x)
    np.testing.assert_array_equal(rec.u, sim.u)


@pytest.mark.serial             # it counts what the recorder got before the failure: alone on the machine
@pytest.mark.parametrize("mode", ["processes", "in-process"])
def test_a_plant_failure_in_the_node_ends_run_all_naming_it_and_keeps_a_readable_recording(tmp_path, mode):
    """At 300 ft the turn (nothing holds altitude) puts the F-16's wing on the ground near 10.7 s: plant_node
    fails naming why and when, run_all exits non-zero saying so, and the MCAP holds every step up to
    there, equal to run_sampled's record of the same failure."""
    import os
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "smrac_ros.tools.run_all", "--config", str(REPO / "config" / "f16_smrac.yaml"),
           "--output", str(out), "--no-report", "-pflight.altitude_ft:=300.0", "-pscenario.duration:=12.0"]
    r = subprocess.run(cmd + (["--in-process"] if mode == "in-process" else []), cwd=REPO, env=dict(os.environ),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode not in (0, 2), r.stderr[-3000:]
    last = r.stderr.strip().splitlines()[-1]
    assert "plant_node" in last and "touched the ground" in last and "t = 10.7" in last, r.stderr[-3000:]
    sc = Scenario.from_yaml(out / "scenario.yaml")
    sim = run_sampled(sc)
    assert sim.meta["status"] == "failed" and "touched the ground" in sim.meta["failure"]
    rec = record_from_mcap(out / "run.mcap", sc)
    n = len(rec.t)
    assert n >= len(sim.t) - 2
    np.testing.assert_array_equal(rec.x, sim.x[:n])


def test_an_unknown_aircraft_is_refused_before_any_node_starts(tmp_path):
    for name, says in (("c172x", "is installed with JSBSim, but only"), ("x15x", "is not an aircraft of the installed")):
        out = tmp_path / name
        assert run_all.main(["--config", str(REPO / "config" / "f16_smrac.yaml"), "--output", str(out),
                             "--no-report", f"-pplant.aircraft:={name}"]) == 2
        assert not (out / "run.mcap").exists()
        with pytest.raises(ScenarioError, match=f"plant.aircraft: '{name}' {says}"):
            build(Scenario.from_yaml(REPO / "config" / "f16_smrac.yaml", {"plant.aircraft": name}))


def test_the_identify_command_writes_the_model_and_the_hinge_slopes_and_refuses_an_untrimmable_condition(tmp_path, capfd):
    import yaml
    tool = I
    out = tmp_path / "f16.yaml"
    assert tool.main(["--pitch-hinges-deg", "10", "0", "5", "--output", str(out)]) == 0
    doc = yaml.safe_load(out.read_text())
    level = I.identified(5000.0, 900.0)
    assert {k: v[0] for k, v in doc["derivatives"].items()} == level.params.derivatives
    assert doc["flight_condition"]["trim_throttle"] == level.trim.throttle
    slopes = I.hinge_slopes(5000.0, 900.0, tuple(math.radians(a) for a in (0.0, 5.0, 10.0)))[0]
    assert {k: v[0] for k, v in doc["pitch_terms"].items()} == slopes
    assert tool.main(["--altitude-ft", "45000", "--airspeed-fps", "320"]) == 2
    assert "identify: flight.altitude_ft 45000" in capfd.readouterr().err


def test_the_autothrottle_holds_the_speed_through_the_turn_and_altitude_is_left_free():
    """f16_smrac, 20 s: V within 3 ft/s of 900 (measured 1.3) while the throttle goes from the level
    trim's 0.35 to about the 9-g turn's 0.9; nothing holds altitude (it ends some hundred feet low)."""
    sc = Scenario.from_yaml(REPO / "config" / "f16_smrac.yaml")
    o = build(sc)
    dt = sc.dt_ns * 1e-9
    V, thr = [], []
    for k in range(sc.steps):
        u = o.controller.command(o.plant.x[:6], o.plant.x[6:8], o.maneuver.sample(k * dt))
        o.controller.step_estimates(dt, u, o.plant.surfaces)
        o.plant.step(u, dt)
        V.append(o.plant.airspeed)
        thr.append(o.plant.throttle)
    assert np.abs(np.array(V) - 900.0).max() < 3.0
    assert max(thr) > 0.8 and abs(thr[-1] - o.plant.trim.throttle) < 0.1
    assert 4000.0 < o.plant.fdm["position/h-sl-ft"] < 5000.0
