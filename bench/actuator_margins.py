"""What each remedy buys against actuator lag and delay: peak errors and time-delay margins.

    python bench/actuator_margins.py [--seeds 1-10] [--workers 2] [--max-delay 40] [--figure PNG]
                                     [--sweep N]

Every row is the paper's disturbed case (``config/paper_disturbed.yaml``) with the F-16's
actuator (20.2 rad/s first-order lag, rate limits aileron 80, rudder 120, elevator 60 deg/s) and
one option of the law. For each perturbation seed it measures, with the sampled-data simulator:

- the peak attitude error, or "diverged" (an attitude error beyond ``scenario.departure_deg``);
- the time-delay margin: the largest extra ``actuators.delay_steps`` (on top of the actuator) for
  which the 20-s run stays in control, by bisection over [0, --max-delay] steps (a margin is
  taken to be monotone: no bounded run above a diverging one is looked for).

The last rows are the paper's three cases without the actuator, with and without the hedge, to
show what the remedy changes where the paper's law already works. ``--figure`` also draws the
diverging and the repaired run of seed 1 (the manual's figure, doc/results/actuator_dynamics.png). ``--sweep N`` also flies seeds
0..N-1 of the disturbed and the ideal case with the batched simulator (``smrac_ros.aircraft.batched``):
how many lose control, the worst peak, how many peak above 8 deg.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.scenario import Scenario  # noqa: E402
from smrac_ros.systems import run_sampled  # noqa: E402
from smrac_ros.aircraft.report import errors_deg  # noqa: E402

F16_ACTUATOR = {"actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": [80.0, 120.0, 60.0]}
PAPER = {"controller.Gamma1_diag": [1000.0] * 3, "controller.Gamma2_diag": [1e4] * 3}


def _scaled_gains(f):
    return {"controller.Gamma1_diag": [1000.0 * f] * 3, "controller.Gamma2_diag": [1e4 * f] * 3}


REMEDIES = {
    "paper law, shipped gains": {},
    "lower gains x0.2": _scaled_gains(0.2),
    "lower gains x0.05": _scaled_gains(0.05),
    "normalised, kappa 10": {"controller.normalize": 10.0},
    "sigma-mod, nu 0.5": {"controller.nu": 0.5},
    "e-mod 1.0": {"controller.e_mod": 1.0},
    "projection box +-50 %": {"controller.box_fraction": 0.5},
    "low-pass 5 rad/s on the adaptive part": {"controller.filter_bandwidth_rad_s": 5.0},
    "hedge (PCH)": {"controller.hedge": True},
    "hedge + box +-50 % (the _actuators configs)": {"controller.hedge": True, "controller.box_fraction": 0.5},
    "no adaptation": {"controller.adapt": False},
}


def peak_attitude_error(overrides) -> float:
    """Peak attitude error [deg] of the disturbed case, inf when it loses control."""
    rec = run_sampled(Scenario.from_yaml(REPO / "config" / "paper_disturbed.yaml", overrides))
    if rec.meta["status"] != "ok":
        return float("inf")
    return float(np.abs(errors_deg(rec)[:, :3]).max())


def time_delay_margin(overrides, max_delay: int) -> int:
    """Largest extra delay_steps that stays in control (-1: not even with none)."""
    def bounded(steps):
        return np.isfinite(peak_attitude_error({**overrides, "actuators.delay_steps": steps}))
    if not bounded(0):
        return -1
    if bounded(max_delay):
        return max_delay
    lo, hi = 0, max_delay
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if bounded(mid) else (lo, mid)
    return lo


def _member(args):
    name, seed, with_actuator, max_delay = args
    ov = {**(F16_ACTUATOR if with_actuator else {}), **REMEDIES.get(name, {}), "perturbation.seed": seed}
    margin = time_delay_margin(ov, max_delay) if with_actuator else None
    return name, seed, with_actuator, peak_attitude_error(ov), margin


def _fmt_peak(rows):
    """Worst peak over the seeds in control, and which seeds lost it."""
    ok = [p for _, p, _ in rows if np.isfinite(p)]
    lost = [s for s, p, _ in rows if not np.isfinite(p)]
    text = f"{max(ok):.2f}" if ok else "-"
    if lost:
        text += f" (seed {', '.join(map(str, lost))} diverged)" if len(lost) <= 3 else f" ({len(lost)} seeds diverged)"
    return text


def figure(path) -> None:
    """Roll error and aileron of seed 1 through the F-16 actuator: paper law, hedged law, no adaptation."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    runs = [("paper law (diverges)", "paper_disturbed", F16_ACTUATOR),
            ("hedged law + box (smrac_actuators)", "smrac_actuators", {}),
            ("no adaptation (smrac_no_adaptation_actuators)", "smrac_no_adaptation_actuators", {})]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for label, config, ov in runs:
        rec = run_sampled(Scenario.from_yaml(REPO / "config" / f"{config}.yaml", ov))
        e = errors_deg(rec)
        if rec.meta["status"] != "ok":
            label += f", control lost at {rec.meta['departure_time']:.2f} s"
        axes[0].plot(rec.t, e[:, 0], label=label)
        axes[1].plot(rec.t, e[:, 1], label=label)
        axes[2].plot(rec.t, np.degrees(rec.applied[:, 0]), label=label)
    for ax, name in zip(axes, ("roll error phi - phi_r [deg]", "pitch error theta - theta_r [deg]",
                               "aileron position [deg]")):
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("paper_disturbed, seed 1, through the F-16 actuator (20.2 rad/s lag, 80/120/60 deg/s)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def sweep(n: int) -> None:
    """Seeds 0..n-1 of the disturbed and the ideal case through the F-16 actuator, batched."""
    from smrac_ros.aircraft.batched import run_batched
    rows = ("paper law, shipped gains", "hedge (PCH)", "hedge + box +-50 % (the _actuators configs)", "no adaptation")
    print(f"\n# seeds 0-{n - 1} through the F-16 actuator (batched simulator)\n")
    print("| option | case | lost control | worst peak in control [deg] | peaks > 8 deg |")
    print("|---|---|---:|---:|---:|")
    for name in rows:
        for config in ("paper_disturbed", "paper_ideal"):
            members = [Scenario.from_yaml(REPO / "config" / f"{config}.yaml",
                                          {**F16_ACTUATOR, **REMEDIES[name], "perturbation.seed": s}) for s in range(n)]
            peaks = np.array([np.abs(errors_deg(r)[:, :3]).max() if r.meta["status"] == "ok" else np.inf
                              for r in run_batched(members)])
            ok = peaks[np.isfinite(peaks)]
            print(f"| {name} | {config} | {int((~np.isfinite(peaks)).sum())} | {ok.max() if ok.size else float('nan'):.2f} "
                  f"| {int((ok > 8.0).sum())} |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-10", help="perturbation seeds, e.g. 1-10 or 1,2,5")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-delay", type=int, default=40, help="bisection bound [control steps]")
    ap.add_argument("--figure", metavar="PNG", help="also draw the diverging and the repaired run (seed 1)")
    ap.add_argument("--sweep", type=int, default=0, metavar="N", help="also fly seeds 0..N-1 batched")
    args = ap.parse_args(argv)
    if args.figure:
        figure(args.figure)
    if "-" in args.seeds:
        a, b = map(int, args.seeds.split("-"))
        seeds = list(range(a, b + 1))
    else:
        seeds = [int(s) for s in args.seeds.split(",")]
    dt_ms = 1e3 / Scenario.from_yaml(REPO / "config" / "paper_disturbed.yaml")["scenario.control_rate_hz"]
    jobs = [(name, s, True, args.max_delay) for name in REMEDIES for s in seeds]
    no_actuator = ("paper law, shipped gains", "hedge (PCH)", "hedge + box +-50 % (the _actuators configs)", "no adaptation")
    jobs += [(name, s, False, 0) for name in no_actuator for s in seeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_member, jobs))
    by = {}
    for name, seed, act, peak, margin in results:
        by.setdefault((name, act), []).append((seed, peak, margin))
    noadapt = {s: p for s, p, _ in by[("no adaptation", True)]}
    print(f"# paper_disturbed + F-16 actuator (20.2 rad/s, 80/120/60 deg/s), seeds {args.seeds}; "
          f"{len(jobs)} members in {time.perf_counter() - t0:.0f} s\n")
    print("| option | peak attitude error, worst seed [deg] | no-adaptation peak / this, worst seed "
          "| time-delay margin [ms], min / median over seeds |")
    print("|---|---:|---:|---:|")
    for name in REMEDIES:
        rows = by[(name, True)]
        ratio = min(noadapt[s] / p if np.isfinite(p) else 0.0 for s, p, _ in rows)
        margins = np.array([m for _, _, m in rows])
        held = margins[margins >= 0] * dt_ms
        lost = [s for s, _, m in rows if m < 0]
        m_txt = f"{held.min():.0f} / {np.median(held):.0f}" if held.size else "-"
        if lost:
            m_txt += f" (seed {', '.join(map(str, lost))}: diverges with none)" if len(lost) <= 3 else \
                f" ({len(lost)} seeds diverge with none)"
        r_txt = "-" if name == "no adaptation" or ratio == 0.0 else f"{ratio:.2f}"
        print(f"| {name} | {_fmt_peak(rows)} | {r_txt} | {m_txt} |")
    print("\n# the paper's disturbed case without the actuator (as in the paper)\n")
    print("| option | peak attitude error, worst seed [deg] |")
    print("|---|---:|")
    for name in no_actuator:
        print(f"| {name} | {_fmt_peak(by[(name, False)])} |")
    if args.sweep:
        sweep(args.sweep)
    return 0


if __name__ == "__main__":
    sys.exit(main())
