"""A campaign file is validated like a scenario, and a member's draws depend on (master seed, index) alone."""

from pathlib import Path

import numpy as np
import pytest

from smrac_ros.campaign.spec import CampaignError, CampaignSpec
from smrac_ros.campaign.summary import clopper_pearson, envelope_percentiles, zero_failure_reliability
from smrac_ros.campaign.runner import ENVELOPE_EDGES, envelope_counts
from smrac_ros.scenario import Scenario
from support.campaigns import DISPERSIONS, campaign_cmd, campaign_yaml, run


def _spec(tmp_path, **kw):
    return CampaignSpec.from_yaml(campaign_yaml(tmp_path, **kw))


@pytest.mark.parametrize("dispersions, criteria, names", [
    ("dispersions:\n  perturbation.sead: {dist: seed}\n", None, "dispersions.perturbation.sead"),
    ("dispersions:\n  perturbation.seed: {dist: gaussian}\n", None, "dispersions.perturbation.seed.dist"),
    ("dispersions:\n  perturbation.fraction: {dist: uniform, low: 0.1}\n", None, "needs high"),
    ("dispersions:\n  perturbation.fraction: {dist: uniform, low: 0.1, high: 1.5}\n", None, "perturbation.fraction"),
    ("dispersions:\n  perturbation.fraction: {dist: uniform, low: 0.5, high: 0.1}\n", None, "low 0.5 is above high 0.1"),
    ("dispersions:\n  initial_errors.attitude_deg: {dist: uniform, low: [-1, -1], high: 1}\n", None,
     "dispersions.initial_errors.attitude_deg.low"),
    ("dispersions:\n  initial_errors.attitude_deg[3]: {dist: uniform, low: -1, high: 1}\n", None, "has no element 3"),
    ("dispersions:\n  perturbation.fraction: {dist: seed}\n", None, "seed draws integers"),
    ("dispersions:\n  perturbation.seed: {dist: direction}\n", None, "direction needs a 3-vector"),
    ("dispersions:\n  controller.adapt: {dist: choice, values: [true, 3]}\n", None, "controller.adapt"),
    ("dispersions:\n  perturbation.seed: {dist: seed, low: 3}\n", None, "dispersions.perturbation.seed.low"),
    (DISPERSIONS, "  - {metric: all.attitude.peek, max: 8}\n", "criteria[0].metric"),
    (DISPERSIONS, "  - {metric: departed}\n", "criteria[0]: needs min or max"),
    (DISPERSIONS, "  - {metric: departed, max: .nan}\n", "criteria[0].max"),
    (DISPERSIONS, "  - {metric: departed, below: 1}\n", "criteria[0].below"),
])
def test_a_bad_dispersion_or_criterion_names_its_key_and_nothing_runs(tmp_path, dispersions, criteria, names):
    kw = {"dispersions": dispersions}
    if criteria is not None:
        kw["criteria"] = criteria
    path = campaign_yaml(tmp_path, **kw)
    with pytest.raises(CampaignError, match=names.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        CampaignSpec.from_yaml(path)
    out = tmp_path / "out"
    r = run(campaign_cmd("--config", path, "--output", out, "--workers", "0"))
    assert r.returncode == 2, r.stderr
    assert names.split(":")[0] in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()                               # nothing ran, nothing written


def test_campaign_keys_and_base_are_checked(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("campaign: {base: paper_disturbed.yaml, runz: 3}\n")
    with pytest.raises(CampaignError, match=r"campaign\.runz: unknown key"):
        CampaignSpec.from_yaml(p)
    p.write_text("campaign: {base: no_such.yaml}\n")
    with pytest.raises(CampaignError, match="campaign.base: 'no_such.yaml' is neither"):
        CampaignSpec.from_yaml(p)
    p.write_text("campaign: {base: paper_disturbed.yaml, overrides: {controller.nu: -1.0}}\n")
    with pytest.raises(CampaignError, match=r"campaign\.overrides\.controller\.nu"):
        CampaignSpec.from_yaml(p)


def test_member_zero_is_the_base_and_draws_depend_on_master_seed_and_index_alone(tmp_path):
    spec = _spec(tmp_path, runs=50)
    base = spec.base()
    assert spec.member_overrides([0]) == [{}]
    assert spec.member_scenarios([0])[0].values == dict(base.values, **{"scenario.name": "t_member_0"})
    alone = spec.member_overrides([17])[0]
    assert spec.member_overrides(list(range(50)))[17] == alone
    assert spec.member_overrides([40, 17, 3])[1] == alone
    assert spec.member_overrides([18])[0] != alone
    # a dispersion added to the file leaves the draws of the others alone (random sampler)
    more = _spec(tmp_path, runs=50, dispersions=DISPERSIONS + "  controller.nu: {dist: uniform, low: 0.0, high: 0.02}\n")
    got = more.member_overrides([17])[0]
    assert {k: v for k, v in got.items() if k != "controller.nu"} == alone
    # another master seed, other draws
    other = CampaignSpec.from_text(campaign_yaml(tmp_path, runs=50).read_text().replace("master_seed: 7", "master_seed: 8"))
    assert other.member_overrides([17])[0] != alone


def test_draws_stay_in_their_distributions(tmp_path):
    spec = _spec(tmp_path, runs=400)
    base = spec.base()
    ovs = spec.member_overrides(list(range(1, 400)))
    att = np.array([o["initial_errors.attitude_deg"] for o in ovs])
    assert att.min() >= -5.0 and att.max() <= 5.0 and att.std() > 2.0          # uniform on [-5, 5]: std 2.89
    d = np.array([o["disturbance.accel_dps2"] for o in ovs])
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), np.linalg.norm(base["disturbance.accel_dps2"]), rtol=1e-12)
    assert abs(d.mean(axis=0)).max() < 1.5                                     # directions spread over the sphere
    alpha = np.array([o["initial_errors.air_data_deg"][0] for o in ovs])
    assert abs(alpha.std() - 0.5) < 0.08 and abs(alpha.mean()) < 0.1
    assert {o["actuators.delay_steps"] for o in ovs} == {0, 1}
    seeds = [o["perturbation.seed"] for o in ovs]
    assert len(set(seeds)) == len(seeds) and all(isinstance(s, int) for s in seeds)


def test_latin_hypercube_puts_one_member_in_every_stratum_of_every_dimension(tmp_path):
    spec = _spec(tmp_path, runs=101, sampler="lhs")
    u = spec.unit_draws(list(range(1, 101)))
    for col in u.T:
        assert sorted(np.floor(col * 100).astype(int)) == list(range(100))
    sob = _spec(tmp_path, runs=65, sampler="sobol").unit_draws(list(range(1, 65)))
    for col in sob.T:                       # a scrambled Sobol' net of 64 points: 2 in each 1/32 of every axis
        assert np.bincount(np.floor(col * 32).astype(int), minlength=32).tolist() == [2] * 32


def test_clopper_pearson_and_zero_failure_reliability_match_their_definitions():
    from scipy.stats import binom
    for k, n in ((0, 59), (3, 100), (97, 100), (100, 100)):
        lo, hi = clopper_pearson(k, n)
        # the exact interval's ends: P(X >= k | lo) = 2.5 %, P(X <= k | hi) = 2.5 % (the open end at 0 or n)
        if k > 0:
            assert abs(binom.sf(k - 1, n, lo) - 0.025) < 1e-9
        if k < n:
            assert abs(binom.cdf(k, n, hi) - 0.025) < 1e-9
    assert abs(zero_failure_reliability(59) - 0.95) < 1e-3                   # the classic 59 runs
    assert zero_failure_reliability(2995) > 0.999


def test_envelope_bands_come_within_one_bin_of_the_exact_percentiles():
    rng = np.random.default_rng(3)
    traces = rng.lognormal(0.0, 1.0, (2000, 5, 3))
    traces[:100, 3:] = np.nan                              # departed members drop out of the later samples
    counts = envelope_counts(traces[:700]) + envelope_counts(traces[700:])   # summed over chunks
    bands = envelope_percentiles(counts, (50, 90, 100))
    ratio = ENVELOPE_EDGES[2] / ENVELOPE_EDGES[1]
    for j, q in enumerate((50, 90, 100)):
        exact = np.nanpercentile(traces, q, axis=0, method="inverted_cdf")
        assert np.all(bands[j] >= exact) and np.all(bands[j] <= exact * ratio * (1 + 1e-12))


@pytest.mark.parametrize("config, axes", [("paper_disturbed.yaml", 3), ("spacecraft_disturbed.yaml", 1)])
def test_the_envelope_figure_draws_every_axis_of_the_trace_under_its_own_label(config, axes):
    """The aircraft's trace has one axis per attitude angle, the spacecraft's one error: a panel each, each
    panel's median that of its own axis (not axis 0's three times)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from smrac_ros.campaign.summary import envelope_figure
    from smrac_ros.scenario import shipped_config
    from smrac_ros.systems import system_of
    system = system_of(Scenario.from_yaml(shipped_config(config)))
    scale = np.array([1.0, 4.0, 16.0])[:axes]
    traces = np.random.default_rng(4).lognormal(0.0, 0.3, (500, 6, axes)) * scale
    fig = envelope_figure(system, envelope_counts(traces), 0.1)
    try:
        panels = fig.axes
        assert len(panels) == axes
        want = system.sigma_labels if axes > 1 else (system.name,)
        assert [ax.get_ylabel() for ax in panels] == [f"|{w} error| [{system.error_unit}]" for w in want]
        medians = [ax.get_lines()[0].get_ydata() for ax in panels]
        ratio = ENVELOPE_EDGES[2] / ENVELOPE_EDGES[1]
        for a, median in enumerate(medians):
            exact = np.percentile(traces[:, :, a], 50, axis=0, method="inverted_cdf")
            assert np.all(median >= exact) and np.all(median <= exact * ratio * (1 + 1e-12))
    finally:
        plt.close(fig)


def test_a_member_scenario_is_a_valid_scenario_file(tmp_path):
    from smrac_ros.tools.campaign import export_text
    spec = _spec(tmp_path, runs=20)
    text = export_text(spec, 13)
    sc = Scenario.from_yaml_text(text)
    assert sc.values == spec.member_scenarios([13])[0].values
    with pytest.raises(CampaignError, match="--export-member: 20 is not a member"):
        export_text(spec, 20)


def test_the_shipped_dask_worker_config_sets_what_the_local_cluster_sets():
    import yaml
    from smrac_ros.scenario import shipped_config
    from smrac_ros.tools.campaign import WORKER_ENVIRON
    doc = yaml.safe_load(open(shipped_config("dask_worker.yaml")))
    assert doc["distributed"]["nanny"]["pre-spawn-environ"] == WORKER_ENVIRON


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[1] / "config").glob("campaign_*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_campaign_is_valid_and_its_members_build(path):
    spec = CampaignSpec.from_yaml(path)
    assert spec.runs >= 100 and spec.criteria
    from smrac_ros.systems import system_of
    for sc in spec.member_scenarios([0, 1]):
        system_of(sc).build(sc)


def test_resume_takes_a_campaign_that_flies_the_same_members_and_refuses_one_that_does_not(tmp_path, capsys):
    """A key moved from the base into the overrides, or one the stored campaign predates (at its default),
    changes no member; any other value does, and the refusal is one line naming the key."""
    import json
    from smrac_ros.campaign.store import campaign_differences
    from smrac_ros.tools import campaign as tool
    spec = CampaignSpec.from_yaml("config/compare_actuators.yaml", runs=4)
    new = json.loads(json.dumps(spec.payload()))
    old = json.loads(json.dumps(spec.payload()))
    old["base_values"] = {**old["base_values"], **old["overrides"]}          # the same values, all in the base
    old["overrides"] = {}
    del old["base_values"]["controller.rls_forgetting"]                       # written before the key existed
    assert campaign_differences(old, new) == []
    changed = dict(old, base_values=dict(old["base_values"], **{"sensors.noise_rates_dps": 0.5}))
    assert campaign_differences(changed, new) == ["the base scenario: sensors.noise_rates_dps"]
    assert campaign_differences(dict(old, runs=5), new) == ["runs"]
    # a tuning of a law this campaign does not fly changes none of its members; of its own law, every one
    retuned = dict(old, base_values=dict(old["base_values"], **{"controller.rls_indi_forgetting": 0.9,
                                                                "controller.lms_filter_rad_s": 20.0}))
    assert campaign_differences(retuned, new) == []
    law = {"controller.law": "rls_indi"}
    assert campaign_differences(dict(retuned, overrides=law), dict(new, overrides=dict(new["overrides"], **law))) == [
        "the base scenario: controller.rls_indi_forgetting"]
    # a sub-campaign of --compare that refuses its --resume: exit 2 and one line, no traceback
    out = tmp_path / "cmp"
    (out / "smrac").mkdir(parents=True)
    (out / "smrac" / "campaign.json").write_text(json.dumps(changed))
    code = tool.main(["--config", "config/compare_actuators.yaml", "--runs", "4", "--compare", "smrac",
                      "--output", str(out), "--resume", "--workers", "0", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("campaign: --resume:") and "sensors.noise_rates_dps" in err[-1]
    assert not any("Traceback" in line for line in err)


def test_a_campaign_that_predates_a_key_counts_at_what_flew_before_it_not_at_its_new_default():
    # the LMS adaptive INDI learned from INDI's own pair (0) before it had a pair of its own (now 20 rad/s)
    import json
    from smrac_ros.campaign.store import campaign_differences
    spec = CampaignSpec.from_yaml("config/compare_actuators.yaml", runs=4).with_overrides(
        {"controller.law": "adaptive_indi"}, name="x")
    new = json.loads(json.dumps(spec.payload()))
    old = json.loads(json.dumps(spec.payload()))
    del old["base_values"]["controller.lms_filter_rad_s"]
    assert campaign_differences(old, new) == ["the base scenario: controller.lms_filter_rad_s"]
    assert campaign_differences(dict(old, base_values=dict(old["base_values"], **{"controller.lms_filter_rad_s": 20.0})),
                                new) == []
