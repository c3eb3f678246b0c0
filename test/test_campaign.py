"""Campaign results: one row per member that equals its own run, whatever the chunking, engine or cluster."""

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from smrac_ros.aircraft import system as airframe
from smrac_ros.campaign import runner
from smrac_ros.aircraft.campaign import flat_metrics
from smrac_ros.campaign.metrics import metric_names, passes
from smrac_ros.campaign.spec import CampaignSpec
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.batched import record_metrics
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled
from smrac_ros.tools import campaign as tool
from support.campaigns import campaign_cmd, campaign_yaml, run


def _rows(path):
    t = pq.read_table(path)
    return {c: t.column(c).to_pylist() for c in t.column_names}


def _same(a, b):
    """Equal tables, NaN equal to NaN."""
    assert a.keys() == b.keys()
    for k in a:
        for x, y in zip(a[k], b[k]):
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (k, x, y)
        assert len(a[k]) == len(b[k])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A 12-member campaign run in this process (no Dask): the results the other runs must equal."""
    tmp = tmp_path_factory.mktemp("reference")
    cfg = campaign_yaml(tmp, runs=12, chunk_size=5)
    assert tool.main(["--config", str(cfg), "--output", str(tmp / "out"), "--workers", "0", "--no-progress",
                      "--time-delay-margin"]) == 0
    return cfg, tmp / "out"


def test_a_member_row_does_not_depend_on_the_chunk_it_ran_in(tmp_path):
    spec = CampaignSpec.from_yaml(campaign_yaml(tmp_path, runs=12))
    p = spec.payload()
    whole = runner.run_members(p, list(range(12)))
    parts = [runner.run_members(p, c) for c in ([5, 6, 7], [0, 1, 2, 3, 4], [8, 9, 10, 11])]
    for name, col in whole["columns"].items():
        got = {m: v for part in parts for m, v in zip(part["columns"]["member"], part["columns"][name])}
        assert [got[m] for m in range(12)] == col or all(
            (x == y) or (x != x and y != y) for x, y in zip([got[m] for m in range(12)], col)), name
    np.testing.assert_array_equal(whole["envelope"], sum(part["envelope"] for part in parts))


def test_every_row_equals_run_sampled_of_the_exported_member_scenario(reference, tmp_path):
    cfg, out = reference
    rows = _rows(out / "members.parquet")
    assert rows["member"] == list(range(12))
    spec = CampaignSpec.from_yaml(cfg)
    for i in (0, 4, 11):
        path = tmp_path / f"m{i}.yaml"
        r = run(campaign_cmd("--config", cfg, "--export-member", i, "--output", path))
        assert r.returncode == 0, r.stderr
        sc = Scenario.from_yaml(path)
        o = build(sc)
        want = flat_metrics(record_metrics(run_sampled(sc, airframe.run_objects(sc, objects=o)), o.maneuver.roll_out_start, sc))
        for name in metric_names(sc):
            have = rows[name][i]
            assert (math.isnan(have) and math.isnan(want[name])) or abs(have - want[name]) <= 1e-9 * max(1, abs(want[name])), \
                (i, name, have, want[name])
        assert rows["passed"][i] == passes(want, spec.criteria)
        assert rows["status"][i] == ("diverged" if want["departed"] else "ok")
    assert rows["initial_errors.attitude_deg[0]"][0] == 5.0                     # member 0: the base, undispersed


def test_summary_states_the_pass_rate_with_its_exact_interval(reference):
    from scipy.stats import binomtest
    cfg, out = reference
    s = json.loads((out / "summary.json").read_text())
    rows = _rows(out / "members.parquet")
    k, n = sum(rows["passed"]), len(rows["member"])
    assert (s["passed"], s["completed"], s["complete"]) == (k, n, True)
    ci = binomtest(k, n).proportion_ci(0.95, method="exact")
    np.testing.assert_allclose(s["pass_rate_ci95"], [ci.low, ci.high], rtol=1e-9)
    peaks = np.array(rows["all.attitude.peak"])
    assert s["metrics"]["all.attitude.peak"]["max"] == np.nanmax(peaks)
    assert s["metrics"]["all.attitude.peak"]["p50"] == pytest.approx(np.nanmedian(peaks))
    assert 0 < k < n                                # the 4.5-deg criterion splits these members
    for p in ("metric_histograms.png", "pass_fail.png", "attitude_envelope.png", "tdm_histogram.png"):
        assert (out / "plots" / p).stat().st_size > 10_000
    worst = s["worst"]
    assert len(worst) == 2 and worst[0]["all.attitude.peak"] == np.nanmax(peaks)
    assert (out / "worst" / f"member_{worst[0]['member']}.yaml").is_file()
    assert (out / "worst" / "errors_beta_phi_theta_psi.png").is_file()


def test_time_delay_margin_is_the_largest_extra_delay_that_stays_in_control(reference):
    cfg, out = reference
    rows = _rows(out / "members.parquet")
    spec = CampaignSpec.from_yaml(cfg)
    assert all(s >= 0 for s in rows["tdm_bounded_steps"])            # every member is in control without delay
    for i in (1, 6):
        margin = rows["tdm_bounded_steps"][i]
        sc = spec.member_scenarios([i])[0]
        own = sc["actuators.delay_steps"]
        at = run_sampled(Scenario.from_flat(sc.values, {"actuators.delay_steps": own + margin}))
        assert at.meta["status"] == "ok"
        if not rows["tdm_bounded_censored"][i]:
            beyond = run_sampled(Scenario.from_flat(sc.values, {"actuators.delay_steps": own + margin + 1}))
            assert beyond.meta["status"] == "diverged"
        assert rows["tdm_pass_steps"][i] <= margin
        assert rows["tdm_bounded_s"][i] == pytest.approx(margin * 0.01)


def test_resume_runs_only_what_is_missing_and_gives_the_uninterrupted_results(reference, tmp_path):
    cfg, ref_out = reference
    out = tmp_path / "out"
    assert tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress"]) == 0
    chunks = sorted((out / "chunks" / "members").glob("*.parquet"))
    assert len(chunks) == 3                                      # chunk_size 5 of 12 members
    chunks[1].unlink()                                           # as if that task had never finished
    (out / "members.parquet").unlink()
    r = run(campaign_cmd("--config", cfg, "--output", out, "--workers", "0"))
    assert r.returncode == 2 and "--resume" in r.stderr          # an existing directory is refused
    assert tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress", "--resume"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["run"]["members"]["members_run"] == 5
    want = {k: v for k, v in _rows(ref_out / "members.parquet").items() if not k.startswith("tdm_")}
    _same(_rows(out / "members.parquet"), want)
    r = run(campaign_cmd("--config", cfg, "--output", out, "--workers", "0", "--resume", "--runs", 13))
    assert r.returncode == 2 and "different campaign (differs in: runs)" in r.stderr


def test_a_local_dask_cluster_gives_the_in_process_results(reference, tmp_path):
    cfg, ref_out = reference
    out = tmp_path / "out"
    r = run(campaign_cmd("--config", cfg, "--output", out, "--workers", 2, "--time-delay-margin"), timeout=600)
    assert r.returncode == 0, r.stderr
    assert "Dask local cluster, 2 worker(s), batched" in r.stderr
    assert "Traceback" not in r.stderr and "CommClosedError" not in r.stderr, r.stderr
    _same(_rows(out / "members.parquet"), _rows(ref_out / "members.parquet"))
    workers = {json.loads((out / "summary.json").read_text())["run"]["engine"]}
    assert workers == {"Dask local cluster, 2 worker(s)"}


def test_the_cluster_closes_even_when_the_clients_close_times_out(capsys):
    """A client whose close times out (a loaded machine) must not leave the cluster to close at interpreter
    exit under it: the cluster is closed anyway, Dask's loggers are back at their level, and one line says so."""
    import logging

    closed = []

    class Part:
        def __init__(self, name, fails):
            self.name, self.fails = name, fails

        def close(self, timeout):
            closed.append(self.name)
            assert logging.getLogger("distributed").level == logging.CRITICAL     # shutdown noise held back
            if self.fails:
                raise TimeoutError(f"timed out after {timeout} s")

    engine = tool.Engine(None, 0)
    engine.client, engine.cluster = Part("client", True), Part("cluster", False)
    before = logging.getLogger("distributed").level
    engine.close()
    assert closed == ["client", "cluster"]
    assert logging.getLogger("distributed").level == before
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["campaign: the Dask cluster did not close cleanly (Part: TimeoutError); the results are complete"]


def test_the_sampled_engine_gives_the_batched_results_to_1e_9(reference, tmp_path):
    cfg, ref_out = reference
    out = tmp_path / "out"
    assert tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress",
                      "--engine", "sampled"]) == 0
    a, b = _rows(out / "members.parquet"), _rows(ref_out / "members.parquet")
    assert a["passed"] == b["passed"] and a["status"] == b["status"]
    for name in metric_names(CampaignSpec.from_yaml(cfg).base()):
        np.testing.assert_allclose(a[name], b[name], rtol=1e-9, atol=1e-9, err_msg=name)


def test_resilience_sweeps_one_uncertainty_with_and_without_adaptation(tmp_path):
    cfg = campaign_yaml(tmp_path, runs=4, duration=2.0, dispersions="dispersions:\n  perturbation.seed: {dist: seed}\n")
    out = tmp_path / "res"
    assert tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress",
                      "--resilience", "perturbation.fraction=0.1,0.5"]) == 0
    res = json.loads((out / "resilience.json").read_text())
    assert [(p["value"], p["variant"]) for p in res["points"]] == [
        (0.1, "adaptive"), (0.1, "no_adaptation"), (0.5, "adaptive"), (0.5, "no_adaptation")]
    assert (out / "resilience.png").stat().st_size > 10_000
    # a point is the campaign with that value: its member rows are that campaign's
    rows = _rows(out / "resilience" / "perturbation.fraction=0.5" / "no_adaptation" / "members.parquet")
    spec = CampaignSpec.from_yaml(cfg).with_overrides({"perturbation.fraction": 0.5, "controller.adapt": False})
    sc = spec.member_scenarios([3])[0]
    o = build(sc)
    want = flat_metrics(record_metrics(run_sampled(sc, airframe.run_objects(sc, objects=o)), o.maneuver.roll_out_start, sc))
    assert rows["all.attitude.peak"][3] == pytest.approx(want["all.attitude.peak"], abs=1e-9)
    r = run(campaign_cmd("--config", cfg, "--output", tmp_path / "x", "--workers", "0", "--resilience",
                         "perturbation.seed=1,2"))
    assert r.returncode == 2 and "perturbation.seed: is dispersed" in r.stderr


def test_a_choice_of_strings_is_a_dispersion_like_any_other(tmp_path):
    """controller.pitch_terms dispersed over none / bias: the column holds the strings each member flew,
    and a member's row is its exported scenario's run (the batch runs pitch-term members one by one)."""
    disp = "dispersions:\n  controller.pitch_terms: {dist: choice, values: [none, bias]}\n  perturbation.seed: {dist: seed}\n"
    cfg = campaign_yaml(tmp_path, runs=6, duration=2.0, dispersions=disp, name="strings")
    out = tmp_path / "out"
    assert tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress"]) == 0
    rows = _rows(out / "members.parquet")
    assert rows["controller.pitch_terms"][0] == "none" and set(rows["controller.pitch_terms"]) == {"none", "bias"}
    i = rows["controller.pitch_terms"].index("bias")
    path = tmp_path / "m.yaml"
    assert run(campaign_cmd("--config", cfg, "--export-member", i, "--output", path)).returncode == 0
    sc = Scenario.from_yaml(path)
    assert sc["controller.pitch_terms"] == "bias"
    o = build(sc)
    want = flat_metrics(record_metrics(run_sampled(sc, airframe.run_objects(sc, objects=o)), o.maneuver.roll_out_start, sc))
    assert abs(rows["all.attitude.peak"][i] - want["all.attitude.peak"]) <= 1e-9


def test_members_that_run_one_by_one_are_spread_over_every_worker():
    """JSBSim members (not batched) get several small tasks a worker; batched members the fewest large ones."""
    from smrac_ros.campaign.spec import CampaignSpec
    from smrac_ros.tools.campaign import chunk_size
    f16 = CampaignSpec.from_yaml("config/compare_f16.yaml", runs=32)
    assert chunk_size(f16, 32, 2) == 4                         # 8 tasks: 4 a worker
    assert chunk_size(f16, 3, 2) == 1
    structured = CampaignSpec.from_yaml("config/compare_actuators.yaml", runs=1000)
    assert chunk_size(structured, 1000, 2) == 500               # one batch a worker
    assert chunk_size(structured, 1000, 2, "sampled") == 125    # run_sampled member by member


def test_a_margins_bar_shows_no_pass_rate_while_a_campaigns_bar_shows_its_own(capsys):
    # a margin's members passed or not in the campaign's run: its bar must not read "pass 0.0%"
    members = tool.Progress(4, 0, 0, "members", True)
    members.update(2, 1)
    members.update(2, 2)
    members.close()
    margins = tool.Progress(4, 0, None, "gain margins", True)
    margins.update(4)
    margins.close()
    lines = [ln for ln in capsys.readouterr().err.replace("\r", "\n").splitlines() if ln.strip()]
    assert "pass 75.0%" in [ln for ln in lines if ln.startswith("members")][-1]
    assert not any("pass" in ln for ln in lines if ln.startswith("gain margins"))
