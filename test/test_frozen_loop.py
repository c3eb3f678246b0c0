"""The frozen loop's frequency-domain margins: the loop copied mid-run flies on bit for bit; on a loop that is
linear they are python-control's margins of the exact discrete loop; freezing stops the learning and only
it; and on a near-linear plug-in loop the frozen gain margin is the time-domain one."""

import math
import textwrap
from types import SimpleNamespace

import control
import numpy as np
import pytest
import scipy.linalg

from smrac_ros.campaign import compare, frozen_loop
from smrac_ros.campaign.runner import GAIN_STEP_DB, gain_margins
from smrac_ros.campaign.spec import CampaignSpec
from smrac_ros.scenario import Scenario
from smrac_ros.systems import RunObjects, run_system, system_of
from smrac_ros.systems.loop import SampledLoop
from support.pointmass_system import write_base


def _pointmass(tmp_path) -> Scenario:
    return Scenario.from_yaml(write_base(tmp_path))


def test_a_loop_copied_mid_run_flies_on_as_the_run_bit_for_bit(tmp_path):
    sc = _pointmass(tmp_path)
    system = system_of(sc)
    whole = run_system(system, sc)
    loop = SampledLoop(system, sc)
    while loop.k < 250 and loop.step():
        pass
    twin = loop.fork()
    while loop.step():
        pass
    while twin.step():
        pass
    assert np.array_equal(loop.record().u, whole.u) and np.array_equal(loop.record().x, whole.x)
    assert np.array_equal(twin.record().u, whole.u[250:]) and np.array_equal(twin.record().x, whole.x[250:])


def test_freezing_stops_the_learned_model_and_leaves_a_law_without_one_as_it_is(tmp_path):
    sc = _pointmass(tmp_path)
    loop = SampledLoop(system_of(sc), sc)
    for _ in range(100):
        loop.step()
    frozen_loop.freeze(loop)
    A_hat = loop.objects.controller.estimates.A_hat.copy()
    for _ in range(100):
        loop.step()
    assert np.array_equal(loop.objects.controller.estimates.A_hat, A_hat)
    assert not np.array_equal(loop.rows["A_hat"][0], A_hat)            # it had learned until then
    indi = SampledLoop(system_of(sc), Scenario.from_flat(sc.values, {"controller.law": "indi"}))
    indi.step()
    frozen_loop.freeze(indi)                                            # no learned model: nothing to stop
    assert indi.step()


class _LinearPlant:
    """x+ = Phi x + Gamma u_prev: the double integrator in two axes held over a period (exact), its input one
    period late (a computational delay: the loop's phase crosses -180 deg below the Nyquist frequency)."""

    def __init__(self, dt):
        Ac = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
        Bc = np.vstack([np.zeros((2, 2)), np.eye(2)])
        M = scipy.linalg.expm(np.block([[Ac, Bc], [np.zeros((2, 6))]]) * dt)
        self.Phi, self.Gamma = M[:4, :4], M[:4, 4:]
        self.x = np.array([0.3, -0.2, 0.0, 0.1])
        self.applied = np.zeros(2)
        self.eta = np.zeros(0)

    def step(self, u, dt):
        self.x = self.Phi @ self.x + self.Gamma @ self.applied
        self.applied = np.asarray(u, dtype=float)
        return self.x.copy()

    def loop(self, K, dt):
        """L(z) = K (zI - Phi)^-1 Gamma z^-1, the loop broken at the input (negative feedback u = -K x)."""
        A = np.block([[self.Phi, self.Gamma], [np.zeros((2, 6))]])
        B = np.vstack([np.zeros((4, 2)), np.eye(2)])
        return control.ss(A, B, np.hstack([K, np.zeros((2, 2))]), np.zeros((2, 2)), dt)


class _StateFeedback:
    """u = -K x, a static law with nothing learned."""

    def __init__(self, K):
        self.K = K
        self.estimates = SimpleNamespace(A_hat=np.zeros((2, 1)), B_hat=np.eye(2))

    def command(self, x, eta, ref):
        return -self.K @ x

    def step_estimates(self, dt, u, applied=None):
        pass


class _Scenario(SimpleNamespace):
    def __getitem__(self, key):
        return {"scenario.name": "linear"}[key]


def test_on_a_linear_loop_the_margins_are_python_controls_of_the_exact_discrete_loop():
    """Broken at the input, u = -K x on the sampled double integrator is L(z) = K (zI - Phi)^-1 Gamma z^-1; the
    loop at a time is L's channel with the other closed, l_1 = L11 - L12 (1 + L22)^-1 L21. The gain margins are
    python-control's on the exact loop's polynomials (the double integrator's crossing near DC, 90 dB down, only
    as far as the frozen loop's grid resolves it); the phase margin is the exact loop's phase where its gain crosses 1
    on a fine grid (python-control's polynomial method misses or misplaces discrete gain crossovers: 55.7 deg
    or none here, where the loop has 59.0 and 61.7)."""
    dt = 0.05
    K = np.array([[3.0, 0.5, 3.0, 0.2], [-0.3, 2.5, 0.1, 3.0]])
    plant = _LinearPlant(dt)
    zero = SimpleNamespace(sigma_r=np.zeros(2), omega_r=np.zeros(2), omega_r_dot=np.zeros(2),
                           as_vector=lambda: np.zeros(4))
    objects = RunObjects(plant, SimpleNamespace(sample=lambda t: zero), _StateFeedback(K), plant.x.copy(),
                         np.zeros((2, 1)), np.eye(2))
    system = SimpleNamespace(name="linear", input_labels=("u1", "u2"), departure=1e6, describe=None,
                             error=lambda x, r: float(np.linalg.norm(x[:2])))
    loop = SampledLoop(system, _Scenario(steps=2000, dt_ns=int(dt * 1e9)), objects)
    for _ in range(40):
        loop.step()
    start = loop.fork()
    frozen = frozen_loop.linearise(start.fork, 400, np.array([1e-3, 1e-3]), system.input_labels)
    got = frozen_loop.margins(frozen)
    assert got["fit"] < 1e-9 and got["order"] == 6

    L = plant.loop(K, dt)
    omega = frozen.omega
    for i, c in enumerate(system.input_labels):
        r = 1 - i
        l_i = L[i, i] - L[i, r] * control.feedback(control.ss([], [], [], 1.0, dt), L[r, r]) * L[r, i]
        gm, _, _, w180, _, _ = control.stability_margins(control.minreal(control.tf(l_i), verbose=False),
                                                         returnall=True)
        gm = np.asarray(gm)[np.asarray(w180) >= 10 * omega[0]]
        assert 0 < got[f"gm_up_{c}_db"] < 20
        assert got[f"gm_up_{c}_db"] == pytest.approx(20 * math.log10(gm[gm > 1].min()), abs=0.02)
        assert not np.any(gm < 1) and got[f"gm_down_{c}_db"] > 40      # the double integrator's, near DC only
        fine = np.linspace(0.01, 0.999 * math.pi / dt, 400_001)
        mag, phase, _ = l_i.frequency_response(fine)
        cross = np.flatnonzero(np.diff(np.sign(mag - 1.0)))
        assert got[f"pm_{c}_deg"] == pytest.approx(np.abs(np.degrees(phase[cross]) % 360 - 180).min(), abs=0.05)
        assert got[f"dm_{c}"] == pytest.approx(control.disk_margins(l_i, omega)[0], rel=1e-4)
    assert got["dm_all"] == pytest.approx(control.disk_margins(L, omega)[0], rel=1e-4)
    assert got["dm_all"] < min(got[f"dm_{c}"] for c in system.input_labels)      # both at once: less room


NEAR_LINEAR = {"pointmass.error": 0.0, "controller.adapt": False, "actuators.bandwidth_rad_s": 30.0,
               "actuators.delay_steps": 12}


def test_on_a_near_linear_plug_in_loop_the_frozen_gain_margin_is_the_time_domain_one(tmp_path):
    """The point mass, its model exact and not learned (the law cancels its drag: the loop is nearly linear),
    with a lagged actuator 240 ms late, so that its gain margin is inside the time-domain grid. Its force limit
    holds an unstable loop in a limit cycle inside the 50-m departure, so the time-domain margin here is the
    criterion's: the force stays within 4 N (3 N as flown; an oscillation that grows passes it). The frozen
    loop's gain margin up at each channel, the worst of its two instants, lies in the time-domain grid's step
    where the loop is lost."""
    sc = Scenario.from_flat(_pointmass(tmp_path).values, NEAR_LINEAR)
    system = system_of(sc)
    frozen = [r for r in frozen_loop.frozen_margins(system, sc, [3.0, 6.0]) if r is not None]
    assert len(frozen) == 2

    text = textwrap.dedent(f"""\
        campaign: {{name: pm, base: {tmp_path / 'pointmass.yaml'}, runs: 1, master_seed: 7, worst_k: 0,
                   overrides: {NEAR_LINEAR}}}
        criteria:
          - {{metric: departed, max: 0}}
          - {{metric: peak_input, max: 4.0}}
        """)
    spec = CampaignSpec.from_text(text, base_dir=tmp_path)
    time_domain = gain_margins(spec.payload(), [0], [True], [True])["columns"]
    for c in system.input_labels:
        fm = min(r[f"gm_up_{c}_db"] for r in frozen)
        td = time_domain[f"gm_up_{c}_pass_db"][0]
        assert 5.0 < td < 15.0 and not time_domain[f"gm_up_{c}_pass_censored"][0]
        assert td - 0.1 <= fm <= td + GAIN_STEP_DB + 0.1, (c, fm, td)      # in control at td, not one step on


def test_compare_reports_each_laws_frozen_margins_with_the_requirement_and_the_time_domain_check(tmp_path):
    """``campaign --compare`` flies the frozen loop on its first ``frozen_members`` members: each member's columns
    are the worst instant of its own run frozen alone, and the comparison judges 6 dB / 45 deg on them."""
    import json

    import pyarrow.parquet as pq

    from smrac_ros.tools import campaign
    _pointmass(tmp_path)
    path = tmp_path / "campaign.yaml"
    path.write_text(textwrap.dedent(f"""\
        campaign: {{name: pm, base: {tmp_path / 'pointmass.yaml'}, runs: 3, master_seed: 7, worst_k: 0,
                   frozen_members: 2, frozen_instants_s: [3.0, 6.0], tdm_max_extra_steps: 8,
                   overrides: {{actuators.bandwidth_rad_s: 30.0, actuators.delay_steps: 6}}}}
        dispersions:
          pointmass.error: {{dist: uniform, low: 0.0, high: 0.5}}
        criteria:
          - {{metric: departed, max: 0}}
        """))
    out = tmp_path / "out"
    assert campaign.main(["--config", str(path), "--workers", "0", "--output", str(out), "--no-progress",
                          "--compare", "smrac,indi", "--no-faults", "--no-resilience"]) == 0
    result = json.loads((out / "comparison.json").read_text())
    spec = CampaignSpec.from_yaml(path)
    for law in ("smrac", "indi"):
        frozen = result["laws"][law]["frozen_margins"]
        table = pq.read_table(out / law / "members.parquet").to_pydict()
        assert table["fm_frozen"][2] is None                    # beyond frozen_members: not flown
        failing, linearised, fits = 0, 0, {}
        for j in (0, 1):
            sc = Scenario.from_flat(spec.member_scenarios([j])[0].values, {"controller.law": law})
            alone = [r for r in frozen_loop.frozen_margins(system_of(sc), sc, [3.0, 6.0]) if r is not None]
            # a member whose actuators are saturated at both instants has an open loop there: no margins
            assert table["fm_frozen"][j] == bool(alone) and table["fm_instants"][j] == len(alone)
            linearised += len(alone)
            if not alone:           # flown, no margin: it misses the requirement
                failing += 1
                continue
            for name in ("gm_up_F_y_db", "pm_F_z_deg", "dm_all"):
                assert table[f"fm_{name}"][j] == min(r[name] for r in alone)
            fits[j] = max(r["fit"] for r in alone)
            failing += not all(min(r[f"gm_{d}_{c}_db"] for r in alone) >= 6.0 and min(r[f"pm_{c}_deg"] for r in alone) >= 45.0
                               for c in ("F_x", "F_y", "F_z") for d in ("up", "down"))
        assert frozen["instants_s"] == [3.0, 6.0] and frozen["members"] == 2 and frozen["linearised"] == linearised
        assert frozen["requirement"]["failing"] == failing
        # the check against the time domain: every channel and direction where both margins are finite and the
        # time-domain one is inside its grid, on the members linearised
        flown = [j for j in (0, 1) if table["fm_frozen"][j]]
        inside = {f"{d}_{c}" for c in ("F_x", "F_y", "F_z") for d in ("up", "down")
                  if any(not table[f"gm_{d}_{c}_bounded_censored"][j] and math.isfinite(table[f"fm_gm_{d}_{c}_db"][j])
                         for j in flown)}
        assert set(frozen["agreement"]) == inside
        # the realisations' error: each member's worst instant, the members over the limit named
        assert [table["fm_fit"][j] for j in flown] == [fits[j] for j in flown]
        assert frozen["fit"]["max"] == max(fits.values()) and frozen["fit"]["p50"] == float(np.median(list(fits.values())))
        assert frozen["fit"]["members_over"] == [j for j in flown if fits[j] > compare.FIT_LIMIT]
    assert all(pq.read_table(out / "indi" / "members.parquet").column("fm_frozen").to_pylist()[:2])   # INDI: linear range
    text = (out / "comparison.md").read_text()
    assert "Frozen loop at the actuators' input" in text and "realisation's error" in text


def test_the_realisations_noise_modes_outside_the_unit_circle_are_dropped_and_a_real_unstable_mode_kept():
    """A stable loop (a real pole and a pair) with a pair outside the unit circle whose residue adds 1e-5 of the
    response over the window: the pair is dropped, the rest is the stable loop's (the same frequency response);
    with the pair's residue as large as the loop's own it is the loop's and stays."""
    dt, steps = 0.01, 300
    stable = control.ss(np.diag([0.99]), [[1.0]], [[0.5]], [[0.0]], dt) + \
        control.ss([[0.95, -0.1], [0.1, 0.95]], [[1.0], [0.0]], [[0.3, 0.2]], [[0.0]], dt)
    r, w = 1.001, 0.2
    pair = [[r * math.cos(w), -r * math.sin(w)], [r * math.sin(w), r * math.cos(w)]]
    peak = np.abs(frozen_loop._markov(stable, steps + 1)).max()
    for size, kept in ((1e-5 * peak / r ** steps, False), (peak, True)):
        noisy = stable + control.ss(pair, [[size], [0.0]], [[1.0, 0.0]], [[0.0]], dt)
        got = frozen_loop._without_spurious_modes(noisy, steps, peak)
        assert got.nstates == (5 if kept else 3)
        rho = np.abs(np.linalg.eigvals(np.asarray(got.A))).max()
        assert (rho > 1.0) == kept
        if not kept:
            omega = np.geomspace(0.1, 300.0, 50)
            np.testing.assert_allclose(got.frequency_response(omega).fresp, stable.frequency_response(omega).fresp,
                                       rtol=1e-3)


def test_a_crossing_at_the_nyquist_frequency_is_a_gain_margin():
    """l(z) = 0.5 / (z - 0.5): the closed loop's pole 0.5 - 0.5 k leaves the unit circle at z = -1 when k = 3, where
    l is real (-1/3) and the frequency grid (below Nyquist) never reaches: the gain margin up is 20 log10 3."""
    dt = 0.01
    l = control.ss([[0.5]], [[1.0]], [[0.5]], [[0.0]], dt)
    omega = np.geomspace(0.01, 0.999 * math.pi / dt, 400)
    up, down, _ = frozen_loop._classical(l, omega)
    assert up == pytest.approx(20 * math.log10(3.0), abs=1e-9)
    assert down == math.inf


class _ReflownBranch:
    """A loop flown again from the start to the instant: its record already holds ``history`` rows; it departs
    ``depart_after`` steps on (a departure adds no row)."""

    def __init__(self, history: int, depart_after: int) -> None:
        self.k, self.dt_ns, self.input_offset = history, 10_000_000, None
        self.rows = {"u": [np.zeros(2)] * history}
        self._left = depart_after

    def step(self) -> bool:
        if self._left == 0:
            return False
        self._left -= 1
        self.rows["u"].append(np.ones(2) * (self.input_offset.sum() if self.input_offset is not None else 0.0))
        self.input_offset = None
        return True


def test_a_branch_flown_again_from_the_start_that_departs_in_the_window_gives_no_frozen_loop():
    # its record's rows before the instant must not fill the window's commands (a JSBSim member's branches)
    window = 200
    frozen = frozen_loop.linearise(lambda: _ReflownBranch(history=1500, depart_after=50), window,
                                   np.array([1e-3, 1e-3]), ("u1", "u2"))
    assert frozen is None
    whole = frozen_loop.linearise(lambda: _ReflownBranch(history=1500, depart_after=window + 1), window,
                                  np.array([1e-3, 1e-3]), ("u1", "u2"))
    assert whole is not None and whole.G.shape == (2, 2, window + 1)
    assert whole.G[:, :, 0] == pytest.approx(np.ones((2, 2)))          # the pulse's own step, from the branch's rows
    assert np.all(whole.G[:, :, 1:] == 0.0)
