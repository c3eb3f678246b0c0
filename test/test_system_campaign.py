"""Campaigns of any system: the plug-in of the test folder dispersed over its own keys, each row equal to
its member flown alone, the pass rate with its interval, and ``--compare`` of its two laws; the
spacecraft's shipped campaign through the same tool."""

import json
import textwrap

import numpy as np
import pyarrow.parquet as pq
import pytest

from smrac_ros.campaign.spec import CampaignError, CampaignSpec
from smrac_ros.campaign.summary import clopper_pearson
from smrac_ros.scenario import Scenario
from smrac_ros.systems import metrics, run_system, system_of
from smrac_ros.tools import campaign
from support.pointmass_system import write_base


def _campaign(tmp_path, runs=6):
    base = write_base(tmp_path)
    path = tmp_path / "campaign.yaml"
    path.write_text(textwrap.dedent(f"""\
        campaign: {{name: pm, base: {base}, runs: {runs}, master_seed: 7, worst_k: 1}}
        dispersions:
          pointmass.error: {{dist: uniform, low: 0.0, high: 0.5}}
          pointmass.wind_n: {{dist: direction}}
        criteria:
          - {{metric: departed, max: 0}}
          - {{metric: final_error, max: 0.2}}
        """))
    return path


def test_a_plug_in_campaign_rows_are_its_members_flown_alone_with_the_pass_rate_and_interval(tmp_path, capsys):
    path = _campaign(tmp_path)
    out = tmp_path / "out"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress"]) == 0
    # the first line says how the members run: the class's batch engine steps them together
    first = capsys.readouterr().err.splitlines()[0]
    assert "6 members in this process (--workers 0), batched" in first, first
    table = pq.read_table(out / "members.parquet").to_pydict()
    spec = CampaignSpec.from_yaml(path)
    assert sorted(table["member"]) == list(range(6))
    for j, member in enumerate(table["member"]):
        sc = spec.member_scenarios([member])[0]
        m = metrics(run_system(system_of(sc), sc))
        for key in ("peak_error", "track_rms", "final_error", "peak_input", "B_error_final"):
            assert table[key][j] == pytest.approx(m[key], rel=1e-9, abs=1e-12), (member, key)
        assert table["passed"][j] == (m["status"] == "ok" and m["final_error"] <= 0.2)
    assert len(set(table["pointmass.error"])) == 6                     # dispersed, one draw a member
    summary = json.loads((out / "summary.json").read_text())
    passed = sum(table["passed"])
    assert summary["passed"] == passed and summary["pass_rate_ci95"] == pytest.approx(clopper_pearson(passed, 6))
    assert set(summary["metrics"]) == {"departed", "departure_time_s", "peak_error", "track_rms", "final_error",
                                       "peak_input", "B_error_initial", "B_error_final", "peak_after_fault"}
    assert (out / "plots" / "attitude_envelope.png").stat().st_size > 0
    assert (out / "worst" / "error.png").stat().st_size > 0


def test_compare_flies_the_plug_ins_laws_on_the_same_members_and_adaptation_removes_the_offset(tmp_path, capsys):
    path = _campaign(tmp_path, runs=4)
    out = tmp_path / "cmp"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress",
                          "--compare", "smrac,dynamic_inversion", "--no-resilience", "--no-margins"]) == 0
    result = json.loads((out / "comparison.json").read_text())
    assert result["system"] == "pointmass" and list(result["laws"]) == ["smrac", "dynamic_inversion"]
    rows = {law: pq.read_table(out / law / "members.parquet").to_pydict() for law in result["laws"]}
    assert rows["smrac"]["pointmass.error"] == rows["dynamic_inversion"]["pointmass.error"]    # the same members
    smrac, fixed = (np.array(rows[law]["final_error"]) for law in ("smrac", "dynamic_inversion"))
    assert np.all(smrac < fixed)
    assert "| smrac | 4/4 |" in (out / "comparison.md").read_text()
    assert campaign.main(["--config", str(path), "--compare", "smrac,mrp_feedback", "--output", str(tmp_path / "no")]) == 2
    assert ("unknown law 'mrp_feedback' (known: smrac, dynamic_inversion, indi, l1, incremental_smrac, adaptive_indi, rls_indi)"
            in capsys.readouterr().err)


def test_a_plug_ins_time_delay_margin_is_the_longest_delay_that_still_passes(tmp_path):
    """The margins delay the class's actuators and sensors, so a plug-in has them. (Its force limit keeps
    a delayed point mass within its 50-m departure, so the criterion here is the peak error: 1.5 m
    without delay, tens of metres once the loop has lost its phase.) The margin found passes, one step
    more does not."""
    path = _campaign(tmp_path, runs=2)
    path.write_text(path.read_text().replace("{metric: final_error, max: 0.2}", "{metric: peak_error, max: 3.0}")
                    .replace("worst_k: 1}", "worst_k: 0, tdm_max_extra_steps: 64}"))
    out = tmp_path / "out"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress",
                          "--time-delay-margin"]) == 0
    table = pq.read_table(out / "members.parquet").to_pydict()
    spec = CampaignSpec.from_yaml(path)
    for j, member in enumerate(table["member"]):
        steps = table["tdm_pass_steps"][j]
        assert 0 < steps < 64, steps
        sc = spec.member_scenarios([member])[0]
        at, past = (metrics(run_system(system_of(s), s))["peak_error"] for s in
                    (Scenario.from_flat(sc.values, {"actuators.delay_steps": d}) for d in (steps, steps + 1)))
        assert at <= 3.0 < past


def test_on_a_finer_grid_the_delay_margin_lies_inside_the_whole_step_one_and_is_the_last_delay_that_passes(tmp_path):
    """``tdm_resolution_s`` below a control step bisects the fractional delay (``actuators.delay_fraction``): the
    margin found is a multiple of the grid inside the whole-step margin's step, passes, and one grid step more
    does not."""
    from smrac_ros.campaign import runner
    path = _campaign(tmp_path, runs=2)
    path.write_text(path.read_text().replace("{metric: final_error, max: 0.2}", "{metric: peak_error, max: 3.0}")
                    .replace("worst_k: 1}", "worst_k: 0, tdm_max_extra_steps: 64}"))
    spec = CampaignSpec.from_yaml(path)
    dt = spec.base().dt_ns * 1e-9
    whole = runner.time_delay_margins(spec.payload(), [0, 1], [True, True], [True, True])["columns"]
    fine_spec = CampaignSpec.from_text(path.read_text().replace("tdm_max_extra_steps: 64", "tdm_max_extra_steps: 64, "
                                                                f"tdm_resolution_s: {dt / 5}"), base_dir=tmp_path)
    fine = runner.time_delay_margins(fine_spec.payload(), [0, 1], [True, True], [True, True])["columns"]
    for j in (0, 1):
        w, f = whole["tdm_pass_s"][j], fine["tdm_pass_s"][j]
        assert w - 1e-12 <= f < w + dt - 1e-12, (w, f)
        grid = round(f / (dt / 5))
        assert abs(f - grid * dt / 5) < 1e-12 and fine["tdm_pass_steps"][j] == int(grid // 5)
        sc = spec.member_scenarios([j])[0]
        at, past = (metrics(run_system(system_of(s), s))["peak_error"]
                    for s in (runner._delayed(sc, grid / 5), runner._delayed(sc, (grid + 1) / 5)))
        assert at <= 3.0 < past
    assert any(f % dt > 1e-9 for f in fine["tdm_pass_s"])        # a fraction of a step was found


def test_resume_with_a_finer_delay_grid_flies_that_margin_again_and_keeps_the_members(tmp_path, capsys):
    path = _campaign(tmp_path, runs=2)
    path.write_text(path.read_text().replace("{metric: final_error, max: 0.2}", "{metric: peak_error, max: 3.0}")
                    .replace("worst_k: 1}", "worst_k: 0, tdm_max_extra_steps: 64}"))
    out = tmp_path / "out"
    args = ["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress", "--time-delay-margin"]
    assert campaign.main(args) == 0
    members = {f.name: f.stat().st_mtime_ns for f in (out / "chunks" / "members").glob("*.parquet")}
    dt = CampaignSpec.from_yaml(path).base().dt_ns * 1e-9
    path.write_text(path.read_text().replace("tdm_max_extra_steps: 64", f"tdm_max_extra_steps: 64, tdm_resolution_s: {dt / 5}"))
    assert campaign.main(args + ["--resume"]) == 0
    assert "the tdm margin is flown again" in capsys.readouterr().err
    assert {f.name: f.stat().st_mtime_ns for f in (out / "chunks" / "members").glob("*.parquet")} == members
    from smrac_ros.campaign import runner
    want = runner.time_delay_margins(CampaignSpec.from_yaml(path).payload(), [0, 1], [True, True], [True, True])["columns"]
    assert pq.read_table(out / "members.parquet").to_pydict()["tdm_pass_s"] == want["tdm_pass_s"]


def test_margins_are_refused_for_a_system_that_delays_neither_its_input_nor_its_sensors(tmp_path, capsys):
    path = _campaign(tmp_path, runs=2)
    base = tmp_path / "pointmass.yaml"
    base.write_text(base.read_text().replace("support.pointmass_system:pointmass", "support.pointmass_system:own_hardware"))
    assert campaign.main(["--config", str(path), "--time-delay-margin", "--output", str(tmp_path / "x")]) == 2
    assert "system pointmass has neither" in capsys.readouterr().err


def test_the_spacecraft_campaign_names_its_own_metrics():
    with pytest.raises(CampaignError, match="criteria\\[0\\].metric: unknown metric 'all.attitude.peak'"):
        CampaignSpec.from_text("campaign: {base: spacecraft_disturbed.yaml}\n"
                               "criteria: [{metric: all.attitude.peak, max: 1.0}]\n")


def test_an_exported_plug_in_member_holds_only_the_keys_its_system_reads_and_flies_as_the_member(tmp_path):
    import yaml
    from smrac_ros.scenario import Scenario, flatten, keys_read, ros_parameters_section
    from smrac_ros.tools.campaign import export_text
    spec = CampaignSpec.from_yaml(_campaign(tmp_path))
    text = export_text(spec, 3)
    exported = Scenario.from_yaml_text(text)
    assert exported.values == spec.member_scenarios([3])[0].values       # the member, nothing lost
    # no key the point mass does not read (it takes the class's actuators, sensors and faults, not the
    # aircraft's names of them)
    for word in ("departure_deg", "min_deg", "noise_rates_dps", "derivatives_fraction", "aircraft", "spacecraft",
                 "maneuver"):
        assert f"{word}:" not in text, word
    assert "pointmass:" in text and "Am_diag" in text
    written = set(flatten(ros_parameters_section(yaml.safe_load(text), "member 3")))
    assert written == set(keys_read(exported.values))


def test_compare_flies_a_plug_ins_fault_cases_over_its_inputs_and_sweeps_its_own_uncertainty(tmp_path):
    """A plug-in names no fault cases: it gets each input at 50 % and the first stuck (the class's faults),
    judged by the peak error after the fault; and the sweep is its own uncertainty (System.uncertainty)."""
    path = _campaign(tmp_path, runs=2)
    path.write_text(path.read_text().replace("  pointmass.error: {dist: uniform, low: 0.0, high: 0.5}\n", ""))
    out = tmp_path / "cmp"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress",
                          "--compare", "smrac,indi", "--no-margins"]) == 0
    result = json.loads((out / "comparison.json").read_text())
    assert list(result["laws"]) == ["smrac", "indi"]                # the class's INDI, as any law
    assert list(result["faults"]) == ["F_x at 50%", "F_y at 50%", "F_z at 50%", "F_x stuck"]
    for case, rows in result["faults"].items():
        for law, row in rows.items():
            assert row["members"] == 2 and np.isfinite(row["peak_after_fault"]["max"]), (case, law)
    # the fault changes the flight: the stuck input's case is another number than the half-effective one
    assert result["faults"]["F_x stuck"]["smrac"] != result["faults"]["F_x at 50%"]["smrac"]
    assert result["resilience"]["key"] == "pointmass.error" and result["resilience"]["values"] == [0.0, 0.3, 0.6]
    md = (out / "comparison.md").read_text()
    assert "| F_x stuck | 2/2: " in md and "Fault cases at 6 s" in md
