"""The batched simulator is run_sampled, member by member (the campaigns' engine)."""

import math

import numpy as np
import pytest

from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.batched import run_batched
from smrac_ros.systems import run_sampled
from smrac_ros.systems.loop import STEP_FIELDS

RECORDED = STEP_FIELDS
# A member flying a saturated limit cycle (bang-bang surfaces, tens of degrees of error) amplifies
# round-off exponentially (measured: 1e-14 rad -> 5e-2 rad in 160 steps), so two correct programs
# that sum in another order part ways. Members that stay this close are held to 1e-9.
WELL_CONDITIONED_DEG = 20.0


def _well_conditioned(rec):
    from smrac_ros.aircraft.report import errors_deg
    return rec.meta["status"] == "diverged" or np.abs(errors_deg(rec)[:, :3]).max() < WELL_CONDITIONED_DEG


def _random_members(n, seed):
    """Members with every option drawn at random (one of them loses control, one is not vectorised: the
    extra pitch terms)."""
    rng = np.random.default_rng(seed)
    members = []
    for i in range(n):
        ov = {"scenario.duration": 4.0, "perturbation.seed": int(rng.integers(0, 1000)),
              "aircraft.parameter_set": str(rng.choice(["A", "B"])),
              "actuators.bandwidth_rad_s": float(rng.choice([0.0, 20.2, 40.0])),
              "actuators.delay_steps": int(rng.integers(0, 4)),
              "actuators.rate_dps": [float(v) for v in rng.choice([0.0, 60.0, 120.0], 3)],
              "controller.hedge": bool(rng.random() < 0.5), "controller.e_mod": float(rng.choice([0.0, 0.3])),
              "controller.normalize": float(rng.choice([0.0, 2.0])), "controller.box_fraction": float(rng.choice([0.0, 0.5])),
              "controller.filter_bandwidth_rad_s": float(rng.choice([0.0, 8.0])), "controller.nu": float(rng.choice([0.0, 0.05])),
              "controller.dead_zone": [float(rng.choice([0.0, 0.04]))] * 3, "controller.adapt": bool(rng.random() < 0.85),
              "controller.alpha_beta_loop": bool(rng.random() < 0.5),
              "controller.Gamma1_diag": [float(rng.choice([200.0, 1000.0]))] * 3,
              "controller.Gamma2_diag": [float(rng.choice([2000.0, 10000.0]))] * 3}
        ov["actuators.gain"] = [float(v) for v in rng.choice([1.0, 0.8, 1.25], 3)]          # drawn last: the rest as before
        ov["actuators.delay_fraction"] = float(rng.choice([0.0, 0.3, 0.75]))                  # and this after it
        members.append(Scenario.from_yaml("config/paper_disturbed.yaml", ov))
    members.append(Scenario.from_yaml("config/paper_disturbed.yaml", {          # the paper's law diverges here
        "scenario.duration": 4.0, "actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": [80.0, 120.0, 60.0]}))
    members.append(Scenario.from_yaml("config/paper_disturbed.yaml", {"scenario.duration": 4.0, "controller.b_floor": 0.2}))
    members.append(Scenario.from_yaml("config/paper_disturbed.yaml", {"scenario.duration": 4.0,
                                                                      "controller.propagate_inverse": True}))
    members.append(Scenario.from_yaml("config/paper_disturbed.yaml", {"scenario.duration": 4.0,
                                                                      "controller.pitch_terms": "bias"}))
    return members


def test_every_member_equals_run_sampled_to_1e_9_with_every_option():
    members = _random_members(8, seed=11)
    batched = run_batched(members)
    assert {r.meta["engine"] for r in batched} == {"batched"}          # the pitch terms' member: its airframe alone
    statuses, held = [], 0
    for sc, b in zip(members, batched):
        s = run_sampled(sc)
        assert b.meta["status"] == s.meta["status"]
        if not _well_conditioned(s):
            continue
        held += 1
        assert b.meta.get("departure_time") == s.meta.get("departure_time")
        for key in RECORDED:
            got, want = getattr(b, key), getattr(s, key)
            assert got.shape == want.shape, key
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=key)
        statuses.append(b.meta["status"])
    assert "diverged" in statuses and "ok" in statuses           # a diverged member did not poison the others
    assert held >= len(members) - 1


def test_metrics_only_mode_accumulates_what_report_metrics_takes_from_the_record():
    from smrac_ros.aircraft.batched import record_metrics
    from smrac_ros.aircraft.build import build
    members = _random_members(5, seed=4)
    got = run_batched(members, keep="metrics")

    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out
    held = 0
    for sc, m in zip(members, got):
        s = run_sampled(sc)
        assert m["status"] == s.meta["status"]
        if not _well_conditioned(s):
            continue
        held += 1
        want = flat(record_metrics(s, build(sc).maneuver.roll_out_start, sc))
        have = flat(m)
        assert set(have) == set(want)
        for key, value in want.items():
            if isinstance(value, str):
                assert have[key] == value, key
            elif isinstance(value, (np.ndarray, tuple)):
                np.testing.assert_allclose(have[key], value, rtol=0, atol=1e-9, err_msg=key)
            elif math.isnan(value):             # e.g. the peak after faults.time_s of a run shorter than that
                assert math.isnan(have[key]), key
            else:
                assert abs(have[key] - value) <= 1e-9 * max(1.0, abs(value)), (key, have[key], value)
    assert {m["status"] for m in got} == {"ok", "diverged"}
    assert held >= len(members) - 1


def test_closed_form_sigma_min_of_every_member_is_the_one_members_and_the_svds():
    from smrac_ros.core.law import _sigma_min3, sigma_min_rows
    rng = np.random.default_rng(5)
    B = rng.normal(size=(500, 3, 3)) * rng.uniform(0.1, 30.0, (500, 3, 1))
    B[0] = np.diag([2.0, 2.0, 2.0])                       # equal singular values (the closed form's corner)
    B[1] = np.diag([5.0, 5.0, 0.5])
    B[2, 2] = B[2, 1]                                     # singular
    want = np.linalg.svd(B, compute_uv=False)[:, -1]
    got = sigma_min_rows(B)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(B).max())
    assert all(got[i] == _sigma_min3(B[i]) for i in range(len(B)))          # the loop's, bit for bit
    np.testing.assert_allclose(sigma_min_rows(B[:, :2, :2]), np.linalg.svd(B[:, :2, :2], compute_uv=False)[:, -1])


def test_the_compiled_plant_sines_are_libms_to_an_ulp():
    from smrac_ros.aircraft.plant_kernel import sincos_array
    x = np.concatenate([np.random.default_rng(2).uniform(-7.0, 7.0, 100_000), [0.0, -0.0, np.pi / 4, np.pi / 2, -np.pi, 1e-300]])
    s, c = sincos_array(x)
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=2.3e-16)


def test_the_laws_compiled_solve_is_numpys():
    """The core law's B^-1 r over the members: the adjugate for 3 x 3 (``law._solve3``'s bits), LAPACK's
    for the rest."""
    from smrac_ros.core.law import _solve3
    from smrac_ros.core.law_kernels import solve_rows
    rng = np.random.default_rng(8)
    for n in (2, 3, 4):
        M = rng.normal(size=(2000, n, n)) * rng.uniform(0.1, 30.0, (2000, n, 1))
        M[0] = np.eye(n)[::-1] * np.arange(1.0, n + 1)                  # needs pivoting
        v = rng.normal(size=(2000, n))
        want = np.linalg.solve(M, v[..., None])[..., 0]
        got = solve_rows(M, v)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        if n == 3:
            assert all(np.array_equal(got[i], _solve3(M[i], v[i])) for i in range(50))


def test_a_reference_read_back_from_its_memo_is_the_generated_one_bit_for_bit():
    """The held reference keeps its on-grid samples; a second pass (a campaign's next run) reads them."""
    from smrac_ros.aircraft.build import build, maneuver, nominal_params
    sc = Scenario.from_yaml("config/smrac_actuators.yaml", {"scenario.duration": 3.0})
    shared = build(sc).maneuver
    times = [k * sc.dt_ns * 1e-9 for k in range(sc.steps + 1)]
    first = [shared.sample(t).as_vector() for t in times]
    again = [shared.sample(t).as_vector() for t in times + [0.4567, 1.0, 2.5]]      # memo, then off the grid
    fresh = maneuver(sc, nominal_params(sc))
    expected = [fresh.sample(t).as_vector() for t in times + [0.4567, 1.0, 2.5]]
    assert all(np.array_equal(a, b) for a, b in zip(first, expected))
    assert all(np.array_equal(a, b) for a, b in zip(again, expected))
    s = shared.sample(1.0)
    s.sigma_r[:] = 99.0                                   # a caller's change never reaches the memo
    assert np.array_equal(shared.sample(1.0).as_vector(), expected[times.index(1.0)])


def test_a_member_run_through_the_process_cache_equals_a_fresh_run_sampled():
    from smrac_ros.aircraft.batched import sampled_member
    sc = Scenario.from_files(["config/indi_actuators.yaml", "config/sensors_flight_grade.yaml"],
                             {"scenario.duration": 3.0, "perturbation.seed": 7})
    expected = run_sampled(sc)
    for _ in range(2):                                    # the second one reads the cached reference
        rec = sampled_member(sc)
        for field in RECORDED:
            assert np.array_equal(np.asarray(getattr(rec, field)), np.asarray(getattr(expected, field))), field


# dynamic inversion on a 60 %-wrong model: some depart, at various times; INDI on it, with a tighter departure
@pytest.mark.parametrize("law", [{"controller.law": "dynamic_inversion"},
                                 {"controller.law": "indi", "scenario.departure_deg": 8.0}], ids=["smrac", "indi"])
def test_a_metrics_batch_that_drops_its_departed_members_still_equals_run_sampled(monkeypatch, law):
    """Compaction (departed rows dropped mid-run: the plants, the law, the sensors and the metrics) changes no
    member's metrics, for SMRAC's law and for one of the class's."""
    from smrac_ros.aircraft.batched import sampled_member
    from smrac_ros.systems import batch
    monkeypatch.setattr(batch, "COMPACT_MIN_MEMBERS", 4)
    kept = []
    keep_rows = batch.SensorRows.keep_rows
    monkeypatch.setattr(batch.SensorRows, "keep_rows", lambda self, rows: (kept.append(len(rows)), keep_rows(self, rows)))
    members = []
    for seed in range(12):
        members.append(Scenario.from_files(["config/smrac_actuators.yaml",
                                            "config/sensors_flight_grade.yaml"],
                                           {"scenario.duration": 8.0, "perturbation.seed": seed, "sensors.seed": seed,
                                            "perturbation.fraction": 0.6, **law}))
    got = run_batched(members, keep="metrics")
    statuses = [r["status"] for r in got]
    assert 3 <= statuses.count("diverged") <= 10, statuses          # members departed, and some stayed
    assert kept and kept[0] < len(members), kept                    # the batch did drop their rows
    for sc, r in zip(members, got):
        want = sampled_member(sc, "metrics")
        assert r["status"] == want["status"]
        assert r.get("departure_time_s") == want.get("departure_time_s")
        np.testing.assert_allclose(r["attitude_trace_deg"], want["attitude_trace_deg"], atol=1e-9, equal_nan=True)
        for phase, errs in want["errors"].items():
            for lab, m in errs.items():
                for what in ("peak", "rms", "final"):
                    assert r["errors"][phase][lab][what] == pytest.approx(m[what], abs=1e-9), (phase, lab, what)
