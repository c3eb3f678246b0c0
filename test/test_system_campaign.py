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
from smrac_ros.systems import metrics, run_system, system_of
from smrac_ros.tools import campaign


def _campaign(tmp_path, runs=6):
    base = tmp_path / "pointmass.yaml"
    base.write_text(textwrap.dedent("""\
        /**:
          ros__parameters:
            system: {name: pointmass, module: "support.pointmass_system:pointmass"}
            scenario: {name: pointmass, duration: 12.0, control_rate_hz: 50.0, plant_substeps: 2}
            controller: {Am_diag: [-1.0, -1.0, -1.0], lam: 1.0, Gamma1_diag: [1.0, 1.0, 1.0],
                         Gamma2_diag: [0.01, 0.01, 0.01]}
        """))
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


def test_a_plug_in_campaign_rows_are_its_members_flown_alone_with_the_pass_rate_and_interval(tmp_path):
    path = _campaign(tmp_path)
    out = tmp_path / "out"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress"]) == 0
    table = pq.read_table(out / "members.parquet").to_pydict()
    spec = CampaignSpec.from_yaml(path)
    assert sorted(table["member"]) == list(range(6))
    for j, member in enumerate(table["member"]):
        sc = spec.member_scenarios([member])[0]
        m = metrics(run_system(system_of(sc), sc))
        for key in ("peak_error", "track_rms", "final_error", "peak_input", "B_error_final"):
            assert table[key][j] == m[key], (member, key)
        assert table["passed"][j] == (m["status"] == "ok" and m["final_error"] <= 0.2)
    assert len(set(table["pointmass.error"])) == 6                     # dispersed, one draw a member
    summary = json.loads((out / "summary.json").read_text())
    passed = sum(table["passed"])
    assert summary["passed"] == passed and summary["pass_rate_ci95"] == pytest.approx(clopper_pearson(passed, 6))
    assert set(summary["metrics"]) == {"departed", "departure_time_s", "peak_error", "track_rms", "final_error",
                                       "peak_input", "B_error_initial", "B_error_final"}
    assert (out / "plots" / "attitude_envelope.png").stat().st_size > 0
    assert (out / "worst" / "error.png").stat().st_size > 0


def test_compare_flies_the_plug_ins_laws_on_the_same_members_and_adaptation_removes_the_offset(tmp_path, capsys):
    path = _campaign(tmp_path, runs=4)
    out = tmp_path / "cmp"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress",
                          "--compare", "smrac,dynamic_inversion", "--no-resilience"]) == 0
    result = json.loads((out / "comparison.json").read_text())
    assert result["system"] == "pointmass" and list(result["laws"]) == ["smrac", "dynamic_inversion"]
    rows = {law: pq.read_table(out / law / "members.parquet").to_pydict() for law in result["laws"]}
    assert rows["smrac"]["pointmass.error"] == rows["dynamic_inversion"]["pointmass.error"]    # the same members
    smrac, fixed = (np.array(rows[law]["final_error"]) for law in ("smrac", "dynamic_inversion"))
    assert np.all(smrac < fixed)
    assert "| smrac | 4/4 |" in (out / "comparison.md").read_text()
    assert campaign.main(["--config", str(path), "--compare", "smrac,indi", "--output", str(tmp_path / "no")]) == 2
    assert "unknown law 'indi' (known: smrac, dynamic_inversion)" in capsys.readouterr().err


def test_the_spacecraft_campaign_refuses_the_aircrafts_margins_and_names_its_metrics(tmp_path, capsys):
    from smrac_ros.scenario import shipped_config
    assert campaign.main(["--config", shipped_config("campaign_spacecraft.yaml"), "--time-delay-margin",
                          "--output", str(tmp_path / "x")]) == 2
    assert "system spacecraft has neither" in capsys.readouterr().err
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
    for word in ("departure_deg", "actuators", "sensors", "faults", "aircraft", "spacecraft", "maneuver"):
        assert f"{word}:" not in text, word                              # no key the point mass does not read
    assert "pointmass:" in text and "Am_diag" in text
    written = set(flatten(ros_parameters_section(yaml.safe_load(text), "member 3")))
    assert written == set(keys_read(exported.values))
