"""What sets a comparison's least input-delay margin: the members at it, and what each of them loses control to.

    python bench/delay_limit.py --comparison runs/compare_actuators [--config config/compare_actuators.yaml]
                                [--laws indi,l1,incremental_smrac] [--examples 3]
                                [--unlimited actuators.rate_dps=[0,0,0]]

Reads each law's ``members.parquet`` of a ``scripts/campaign --compare`` run (its ``tdm_bounded_s``: the largest
extra input delay with which a member stays in control over the whole run, on the campaign's grid,
``campaign.tdm_resolution_s`` or whole control steps). For every law it prints the least margin, how many members
share it and the margins' lowest values, and for up to ``--examples`` of the members at the least margin (lowest
index first) flies, one member at a time (``run_sampled``):

- **at the margin** and **one grid step beyond**: the peak error of each, when the second departs, and when the
  two runs part (their errors more than 1 % of the departure limit apart: where the oscillation that ends the
  run starts);
- **what the inputs do** in the second before departure: the share of steps each input's actuator spends on
  its rate limit (its position moving at 98 % of the limit or more over the period) and on a position limit;
- **three counterfactuals one grid step beyond the margin:** the actuators' rate limits removed
  (``--unlimited``, the system's own key), the departure limit doubled (``scenario.departure_deg``: does the loop
  diverge, or was it a bounded excursion past the criterion?), and the member without its dispersion (no
  initial errors and no disturbance: the reference and the perturbed plant alone); for each, in control or when
  it departs, and without rate limits, how much further the delay goes (whole control steps on).

Exits 0 (a measurement).
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.campaign import runner  # noqa: E402
from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.scenario import Scenario  # noqa: E402
from smrac_ros.systems import run_system, system_of  # noqa: E402

DELAY = "actuators.delay_steps"
UNDISPERSED = {"initial_errors.attitude_deg": [0.0, 0.0, 0.0], "initial_errors.body_rates_dps": [0.0, 0.0, 0.0],
               "initial_errors.air_data_deg": [0.0, 0.0], "disturbance.accel_dps2": [0.0, 0.0, 0.0]}
PART_FRACTION = 0.01          # two runs part where their errors differ by this much of the departure limit
SCAN_STEPS = 15               # how far past the margin the rate-limit-free delay is stepped


def fly(sc: Scenario, over: dict):
    """(record, the built objects, the system) of ``sc`` with the scenario keys ``over``, flown by ``run_sampled``'s
    loop."""
    sc = Scenario.from_flat(sc.values, over) if over else sc
    system = system_of(sc)
    objects = system.build(sc)
    return run_system(system, sc, objects), objects, system


def _status(rec) -> str:
    if rec.meta["status"] == "ok":
        return "in control"
    return f"departs at {rec.meta.get('departure_time', rec.t[-1]):.2f} s"


def limits_before(rec, objects, window_s: float = 1.0):
    """Per input: the share of the last ``window_s`` of the record on its rate limit and on a position limit."""
    plant, act = objects.plant, None
    for _ in range(4):            # through a system's adapters (``inner``, ``plant``) to the class's actuators
        act = getattr(plant, "actuator", None)
        if act is not None:
            break
        plant = getattr(plant, "inner", None) or getattr(plant, "plant", None)
    if act is None or len(rec.t) < 3:
        return None
    dt = rec.meta["dt"]
    n = max(2, int(round(window_s / dt)))
    applied = rec.applied[-n:]
    rate = np.abs(np.diff(applied, axis=0)) / dt
    limit = np.array(act.rate, dtype=float)
    on_rate = (rate >= 0.98 * limit).mean(axis=0)
    lo, hi = np.array(act.lo, dtype=float), np.array(act.hi, dtype=float)
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    on_pos = ((applied <= lo + 1e-3 * span) | (applied >= hi - 1e-3 * span)).mean(axis=0)
    return on_rate, on_pos


def parted_at(a, b, departure: float):
    """The first time the errors of two records part by ``PART_FRACTION`` of the departure limit."""
    n = min(len(a.error), len(b.error))
    apart = np.abs(a.error[:n] - b.error[:n]) > PART_FRACTION * departure
    return float(a.t[int(np.argmax(apart))]) if apart.any() else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--comparison", required=True, help="a scripts/campaign --compare output directory")
    ap.add_argument("--config", default=str(REPO / "config" / "compare_actuators.yaml"))
    ap.add_argument("--laws", default="", help="default: every law of the comparison")
    ap.add_argument("--examples", type=int, default=3)
    ap.add_argument("--unlimited", default="actuators.rate_dps=[0,0,0]",
                    help="KEY=VALUE that removes the actuators' rate limits (the system's own key)")
    args = ap.parse_args(argv)
    import pyarrow.parquet as pq
    root = Path(args.comparison)
    laws = [w for w in args.laws.split(",") if w] or sorted(p.parent.name for p in root.glob("*/members.parquet"))
    key, value = args.unlimited.split("=", 1)
    unlimited = {key: ast.literal_eval(value)}
    spec = CampaignSpec.from_yaml(args.config)
    base = spec.member_scenarios([0])[0]
    dt = base.dt_ns * 1e-9
    grid = spec.tdm_resolution_s or dt              # the margin's grid: the campaign's
    own = base[DELAY] + base["actuators.delay_fraction"]

    def delayed(sc, extra_s, over=None):
        """``sc`` with ``extra_s`` more input delay (whole steps and a fraction) and ``over``."""
        d = runner._delayed(sc, extra_s / dt)
        return Scenario.from_flat(d.values, over) if over else d

    def ms(extra_s):
        return f"{(own * dt + extra_s) * 1e3:.0f} ms"

    for law in laws:
        t = pq.read_table(root / law / "members.parquet").to_pydict()
        if "tdm_bounded_s" not in t:
            print(f"\n## {law}: no input-delay margin in {root / law}")
            continue
        members = [(round(s / grid), m) for s, m, st in zip(t["tdm_bounded_s"], t["member"], t["status"])
                   if st == "ok" and s == s]
        least = min(g for g, _ in members)
        at = sorted(m for g, m in members if g == least)
        values, counts = np.unique([g for g, _ in members], return_counts=True)
        low = ", ".join(f"{ms(v * grid)}: {c}" for v, c in list(zip(values, counts))[:6])
        print(f"\n## {law}: least input-delay margin {ms(least * grid)} (the total delay in control), {len(at)} of "
              f"{len(members)} members at it; the lowest values: {low}")
        for m in at[:args.examples]:
            sc = Scenario.from_flat(spec.member_scenarios([m])[0].values, {"controller.law": law})
            departure = system_of(sc).departure
            margin, beyond_s = least * grid, (least + 1) * grid
            inside, _, _ = fly(delayed(sc, margin), {})
            beyond, objects, system = fly(delayed(sc, beyond_s), {})
            print(f"- member {m}: at {ms(margin)} {_status(inside)} (peak error {inside.error.max():.2f}); "
                  f"at {ms(beyond_s)} {_status(beyond)}, the runs part at "
                  f"{parted_at(inside, beyond, departure) or float('nan'):.2f} s")
            lim = limits_before(beyond, objects)
            if lim is not None:
                labels = system.input_labels
                print("  - the last second before: on the rate limit " +
                      ", ".join(f"{c} {100 * v:.0f} %" for c, v in zip(labels, lim[0])) +
                      "; on a position limit " + ", ".join(f"{c} {100 * v:.0f} %" for c, v in zip(labels, lim[1])))
            free, _, _ = fly(delayed(sc, beyond_s, unlimited), {})
            wide, _, _ = fly(delayed(sc, beyond_s, {"scenario.departure_deg": 2 * sc["scenario.departure_deg"]}), {})
            calm, _, _ = fly(delayed(sc, beyond_s, {k: v for k, v in UNDISPERSED.items() if k in sc.values}), {})
            print(f"  - one grid step beyond: without rate limits {_status(free)}; with twice the departure limit "
                  f"{_status(wide)} (peak error {wide.error.max():.1f}); undispersed {_status(calm)}")
            if free.meta["status"] == "ok":           # how far the rate limits moved it: on the whole-step grid
                for extra in range(1, SCAN_STEPS + 1):
                    r, _, _ = fly(delayed(sc, beyond_s + extra * dt, unlimited), {})
                    if r.meta["status"] != "ok":
                        print(f"  - without rate limits in control at {ms(beyond_s + (extra - 1) * dt)}, not at "
                              f"{ms(beyond_s + extra * dt)}")
                        break
                else:
                    print(f"  - without rate limits in control to at least {ms(beyond_s + SCAN_STEPS * dt)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
