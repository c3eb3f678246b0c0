"""campaign --compare: every law flies the same members and noise draws, and each row is its member's run."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from smrac_ros.campaign import runner
from smrac_ros.aircraft.campaign import FAULT_CASES
from smrac_ros.campaign.compare import parse_laws
from smrac_ros.aircraft.campaign import flat_metrics
from smrac_ros.campaign.spec import CampaignSpec
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.batched import sampled_member
from smrac_ros.systems import run_sampled
from smrac_ros.tools import campaign as tool

RUNS, DURATION = 4, 7.5
LAWS = ("smrac", "l1")          # INDI flies the same code path (its batch and rows: test_laws)
COMPARE_YAML = """\
campaign:
  name: cmp
  base: [smrac_actuators.yaml, sensors_mems.yaml]
  overrides: {scenario.duration: %s}
  runs: %d
  master_seed: 11
  worst_k: 0
  tdm_max_extra_steps: 8
dispersions:
  perturbation.seed: {dist: seed}
  sensors.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
criteria:
  - {metric: departed, max: 0}
""" % (DURATION, RUNS)


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compare")
    cfg = tmp / "cmp.yaml"
    cfg.write_text(COMPARE_YAML)
    out = tmp / "out"
    code = tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress",
                      "--compare", ",".join(LAWS), "--no-margins", "--resilience", "perturbation.fraction=0.2,0.6"])
    assert code == 0
    return cfg, out, json.loads((out / "comparison.json").read_text())


def _table(path):
    t = pq.read_table(path)
    return {c: t.column(c).to_pylist() for c in t.column_names}


def test_every_law_flies_the_same_members_with_the_same_noise(compared):
    _cfg, out, result = compared
    assert list(result["laws"]) == list(LAWS)
    tables = {law: _table(out / law / "members.parquet") for law in LAWS}
    for law in LAWS[1:]:
        for col in ("member", "perturbation.seed", "sensors.seed", "initial_errors.attitude_deg[0]"):
            assert tables[law][col] == tables["smrac"][col], (law, col)
    assert len(set(tables["smrac"]["sensors.seed"][1:])) == RUNS - 1          # dispersed: a draw per member
    assert set(result["faults"]) == set(FAULT_CASES) and all(set(v) == set(LAWS) for v in result["faults"].values())
    assert [p["value"] for p in result["resilience"]["laws"]["l1"]] == [0.2, 0.6]
    for name in ("compare_distributions.png", "compare_envelopes.png", "compare_resilience.png"):
        assert (out / "plots" / name).stat().st_size > 10_000
    md = (out / "comparison.md").read_text()
    assert all(f"| {law} |" in md for law in LAWS) and "rudder stuck" in md


def test_every_row_equals_run_sampled_of_the_exported_member(compared, tmp_path):
    cfg, out, result = compared
    for law in LAWS:
        table = _table(out / law / "members.parquet")
        for i in (0, RUNS - 1):
            path = tmp_path / f"{law}_{i}.yaml"
            assert tool.main(["--config", str(cfg), "--export-member", str(i), "--output", str(path),
                              "-p", f"controller.law:={law}"]) == 0
            sc = Scenario.from_yaml(path)
            assert sc["controller.law"] == law
            rec = run_sampled(sc)
            e = np.degrees(np.abs(rec.x[:, :3] - rec.ref[:, :3]).max(1))
            row = table["member"].index(i)
            assert table["all.attitude.peak"][row] == pytest.approx(e.max(), abs=1e-9)
            last = rec.t >= DURATION - 2.0 - 1e-12
            assert table["last_2s.attitude.peak"][row] == pytest.approx(e[last].max(), abs=1e-9)
            rate = np.degrees(np.sqrt(np.mean((np.diff(rec.applied, axis=0) / rec.meta["dt"]) ** 2, axis=0))).max()
            assert table["surface_rate_rms_dps"][row] == pytest.approx(rate, abs=1e-9)
        # and the comparison's numbers are this table's
        assert result["laws"][law]["peak"]["max"] == pytest.approx(max(table["all.attitude.peak"]), abs=1e-12)


def test_a_fault_row_is_the_member_flown_with_that_fault(compared):
    cfg, out, result = compared
    spec = CampaignSpec.from_yaml(cfg)
    case, over = "aileron at 30 %", FAULT_CASES["aileron at 30 %"]
    for law in LAWS:
        folder = out / law / "faults" / "aileron_at_30_pct"
        table = _table(folder / "members.parquet")
        sc = spec.with_overrides(dict(over, **{"controller.law": law, "faults.time_s": 6.0})).member_scenarios([2])[0]
        row = flat_metrics(sampled_member(sc, "metrics"))
        k = table["member"].index(2)
        assert table["after_fault.attitude.peak"][k] == pytest.approx(row["after_fault.attitude.peak"], abs=1e-9)
        assert result["faults"][case][law]["members"] == RUNS


def test_the_sensor_latency_margin_is_the_largest_latency_that_stays_in_control(compared):
    cfg, _out, _result = compared
    spec = CampaignSpec.from_yaml(cfg).with_overrides({"controller.law": "indi", "scenario.duration": 4.0})
    res = runner.time_delay_margins(spec.payload(), [1, 2], [True, True], [True, True], "batched", "tlm")
    for j, i in enumerate((1, 2)):
        steps = res["columns"]["tlm_bounded_steps"][j]
        assert 0 <= steps <= spec.tdm_max_extra_steps
        sc = spec.member_scenarios([i])[0]
        at = run_sampled(Scenario.from_flat(sc.values, {"sensors.latency_steps": sc["sensors.latency_steps"] + steps}))
        assert at.meta["status"] == "ok"
        if steps < spec.tdm_max_extra_steps:
            past = Scenario.from_flat(sc.values, {"sensors.latency_steps": sc["sensors.latency_steps"] + steps + 1})
            assert run_sampled(past).meta["status"] == "diverged"
        else:
            assert res["columns"]["tlm_bounded_censored"][j]


def test_a_gain_margin_is_the_largest_gain_step_that_stays_in_control(compared):
    """Each search (a channel, up or down; all of them) ends on a gain the member flies in control and, below the
    grid's end, one step further on a gain it departs at; the table names every search."""
    cfg, _out, _result = compared
    spec = CampaignSpec.from_yaml(cfg).with_overrides({"controller.law": "indi", "scenario.duration": 4.0})
    res = runner.gain_margins(spec.payload(), [1], [True], [True], "batched")
    cols = res["columns"]
    searches = runner.gain_searches(("aileron", "rudder", "elevator"))
    assert len(searches) == 8 and all(f"gm_{d}_{c}_bounded_db" in cols for d, c in searches)
    sc = spec.member_scenarios([1])[0]
    for search in (("up", "all"), ("down", "elevator")):
        db = cols[f"gm_{search[0]}_{search[1]}_bounded_db"][0]
        steps = int(round(db / runner.GAIN_STEP_DB))
        assert run_sampled(runner._gained(sc, search, steps)).meta["status"] == "ok"
        if steps < runner.GAIN_TOP:
            assert run_sampled(runner._gained(sc, search, steps + 1)).meta["status"] == "diverged"
        else:
            assert cols[f"gm_{search[0]}_{search[1]}_bounded_censored"][0]
    gained = runner._gained(sc, ("up", "rudder"), 2)
    np.testing.assert_allclose(gained["actuators.gain"], [1.0, 10 ** (1.0 / 20), 1.0])


def test_bad_law_lists_are_refused_naming_the_law(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown law 'pid'"):
        parse_laws("smrac,pid", Scenario.from_yaml("config/paper_disturbed.yaml"))
    with pytest.raises(ValueError, match="distinct laws"):
        parse_laws("smrac,smrac", Scenario.from_yaml("config/paper_disturbed.yaml"))
    assert tool.main(["--compare", "smrac,pid", "--output", str(tmp_path / "x")]) == 2
    assert "--compare: unknown law 'pid'" in capsys.readouterr().err


def test_order_statistics_say_how_many_members_a_requirement_needs():
    """Hanson and Beard: none failing in n members shows p of cases at confidence 1 - p^n, so 230 members for
    99 % at 90 % (229 fall short) and 459 for 99 % at 99 %; a failure costs confidence, and it is the exact
    binomial tail (brute-force sum)."""
    from math import comb
    from smrac_ros.campaign.compare import met_with_confidence
    assert met_with_confidence(230, 0, 0.99) >= 0.90 > met_with_confidence(229, 0, 0.99)
    assert met_with_confidence(459, 0, 0.99) >= 0.99 > met_with_confidence(458, 0, 0.99)
    assert met_with_confidence(230, 0, 0.99) == pytest.approx(1 - 0.99 ** 230, abs=1e-12)
    n, k, p = 300, 2, 0.99
    tail = sum(comb(n, i) * (1 - p) ** i * p ** (n - i) for i in range(k + 1))      # P(at most k misses)
    assert met_with_confidence(n, k, p) == pytest.approx(1 - tail, abs=1e-12)
    assert met_with_confidence(n, 3, p) < met_with_confidence(n, 2, p)


def test_the_margins_tables_say_whose_members_out_of_control_they_leave_out():
    from smrac_ros.aircraft.campaign import compare_markdown
    from smrac_ros.campaign.compare import margins_note
    margin = {"count": 3, "nan": 1, "min": 0.1, "p50": 0.2}
    laws = {"smrac": {"members": 4, "in_control": 4, "input_delay_margin": margin},
            "dynamic_inversion": {"members": 4, "in_control": 3, "input_delay_margin": margin}}
    note = margins_note({"laws": laws})
    assert len(note) == 2 and "dynamic_inversion 3 of 4" in note[1] and "smrac" not in note[1]
    assert margins_note({"laws": {"smrac": laws["smrac"]}}) == []
    # no margins flown: nothing to say of them
    assert margins_note({"laws": {"dynamic_inversion": {"members": 4, "in_control": 3}}}) == []
    row = {"peak": {}, "turn_rms": {}, "final": {}, "surface_rate_rms": {}, "rate_limit_time": {},
           "B_hat_error_smaller_at_end": 0.5}
    text = "\n".join(compare_markdown({"campaign": "c", "members": 4,
                                       "laws": {k: dict(v, **row) for k, v in laws.items()}}, [], 6.0))
    assert note[1] in text
