"""f16_results: the manual's JSBSim F-16 results, beside the structured plant's.

    f16_results [--output DIR]

The paper's law on JSBSim's F-16 (the F-16 study's results; the shipped law's are the comparison's,
``doc/results/compare_f16.md``). Runs (in-process, ``run_sampled``) the three ``config/f16_smrac*.yaml``
scenarios (the paper's hedged law and regressor), f16_smrac again with the extra pitch terms
(``controller.pitch_terms: bias_hinges``), and the structured plant's ``smrac_*actuators`` configs (the
same hedged law, box and actuators). Writes to ``DIR`` (default
``doc/results``, which the manual's JSBSim page shows):

- ``f16_results.md``: per maneuver phase, the max, RMS and final of the attitude, rate and alpha/beta
  errors (at each instant the largest component's magnitude), one table per group;
- ``f16_attitude_errors.png``: the attitude errors of the F-16 runs;
- ``f16_structural_mismatch.png``: along f16_smrac_ideal, JSBSim's omega' (central differences of the
  recorded rates) against the nominal structured model's A g + B delta + H (the identified model in
  the paper's structure, and with the identified hinge terms), per axis.

The Markdown is printed as well. Exit status 0, 2 on a bad scenario.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario, ScenarioError, shipped_config
from smrac_ros.aircraft.build import AircraftObjects, build
from smrac_ros.aircraft import system as airframe
from smrac_ros.systems import RunRecord, run_sampled
from smrac_ros.aircraft.report import PHASES, errors_deg, phases, save_figure
from smrac_ros.errors import exits_on_setup_error

# (label, config, overrides)
RUNS: Tuple[Tuple[str, str, dict], ...] = (
    ("F-16 ideal", "f16_smrac_ideal.yaml", {}),
    ("F-16 disturbed", "f16_smrac.yaml", {}),
    ("F-16 disturbed, + pitch terms", "f16_smrac.yaml", {"controller.pitch_terms": "bias_hinges"}),
    ("F-16 no adaptation", "f16_smrac_no_adaptation.yaml", {}),
    ("structured ideal", "smrac_ideal_actuators.yaml", {}),
    ("structured disturbed", "smrac_actuators.yaml", {}),
    ("structured no adaptation", "smrac_no_adaptation_actuators.yaml", {}),
)
GROUPS = (("attitude", slice(0, 3), "deg"), ("rate", slice(3, 6), "deg/s"), ("alpha/beta", slice(6, 8), "deg"))


def phase_masks(rec: RunRecord, sc: Scenario, roll_out_start: float) -> Dict[str, np.ndarray]:
    return phases(rec.t, sc["maneuver.roll_in_start"], sc["maneuver.roll_duration"], roll_out_start)


def phase_errors(rec: RunRecord, masks: Dict[str, np.ndarray]) -> Dict[str, Dict[str, Tuple[float, float, float]]]:
    """{group: {phase: (max, RMS, final)}} of ``|e|_inf`` over each group's components."""
    e = np.abs(errors_deg(rec))
    out: Dict[str, Dict[str, Tuple[float, float, float]]] = {}
    for name, cols, _ in GROUPS:
        worst = e[:, cols].max(axis=1)
        out[name] = {ph: (float(worst[m].max()), float(np.sqrt(np.mean(worst[m] ** 2))), float(worst[m][-1]))
                     for ph, m in masks.items() if m.any()}
    return out


def markdown(results: Sequence[Tuple[str, str, dict]]) -> str:
    """One table per error group: a row per run, a column per phase, cells max / RMS / final."""
    lines: List[str] = []
    for name, _, unit in GROUPS:
        lines += [f"**{name} error [{unit}]**, max / RMS / final per phase", "",
                  "| run | status | " + " | ".join(PHASES) + " |", "|---|---|" + "---:|" * len(PHASES)]
        for label, status, err in results:
            cells = [" / ".join(f"{v:.2f}" for v in err[name][ph]) if ph in err[name] else "-" for ph in PHASES]
            lines.append(f"| {label} | {status} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def mismatch(rec: RunRecord, o: AircraftObjects) -> Dict[str, np.ndarray]:
    """omega' along a JSBSim run: JSBSim's, the identified model's (paper structure), with its hinge terms."""
    sc = o.scenario
    dt = float(rec.t[1] - rec.t[0])
    k = np.arange(1, len(rec.t) - 1)
    measured = (rec.x[k + 1, 3:6] - rec.x[k - 1, 3:6]) / (2.0 * dt)     # central differences, O(dt^2)
    out = {"t": rec.t[k], "jsbsim": measured}
    from smrac_ros.aircraft.identify import hinge_slopes
    truth = o.truth.paper_structure()                 # the identified model (records' A_true)
    hinges = ac.make_pitch_terms("hinges", sc["controller.pitch_hinges_deg"])
    slopes = hinge_slopes(sc["flight.altitude_ft"], sc["flight.airspeed_fps"], tuple(t.breakpoint for t in hinges))[0]
    for label, P in (("paper", truth), ("hinges", truth.with_pitch_terms(hinges, slopes))):
        A, B, g, H = ac.a_matrix(P), ac.b_matrix(P), ac.make_regressor(P), ac.make_H(P)
        # the surfaces at t_k are the positions the previous step left (record: after each step)
        out[label] = np.array([A @ g(x[0:3], x[3:6], x[6:8]) + B @ s + H(x[0:3], x[3:6], x[6:8])
                               for x, s in zip(rec.state[k], rec.applied[k - 1])])
    return out


def figures(runs: Dict[str, Tuple[RunRecord, AircraftObjects]], mis: Dict[str, np.ndarray], outdir: Path) -> List[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for label in ("F-16 disturbed", "F-16 disturbed, + pitch terms", "F-16 no adaptation", "F-16 ideal"):
        rec, _ = runs[label]
        e = errors_deg(rec)
        for i, ax in enumerate(axes):
            ax.plot(rec.t, e[:, i], label=label, lw=1.2 if "no adaptation" not in label else 0.8)
    for ax, lab in zip(axes, ("phi", "theta", "psi")):
        ax.set_ylabel(f"{lab} error [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    paths.append(save_figure(fig, axes[-1:], "JSBSim F-16, the paper's 9-g 180-deg turn through the F-16's actuators "
                             "(seed 1)", outdir / "f16_attitude_errors.png", 110))

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    D = np.degrees
    for i, (ax, lab) in enumerate(zip(axes, ("p'", "q'", "r'"))):
        ax.plot(mis["t"], D(mis["jsbsim"][:, i]), "k", lw=1.4, label="JSBSim")
        ax.plot(mis["t"], D(mis["paper"][:, i]), "C3", lw=1.0, label="nominal model, the paper's structure")
        if i == 1:
            ax.plot(mis["t"], D(mis["hinges"][:, i]), "C0--", lw=1.0, label="nominal model + identified alpha hinges")
        ax.set_ylabel(f"{lab} [deg/s^2]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    paths.append(save_figure(fig, axes[-1:], "Structural mismatch along f16_smrac_ideal: omega' of JSBSim's F-16 and "
                             "of the identified structured model", outdir / "f16_structural_mismatch.png", 110))
    return paths


@exits_on_setup_error("f16_results")
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="f16_results", description=__doc__.split("\n\n")[0])
    ap.add_argument("--output", default="doc/results", help="directory for f16_results.md and the figures (default doc/results, which the manual shows)")
    args = ap.parse_args(argv)
    outdir = Path(args.output)
    outdir.mkdir(parents=True, exist_ok=True)
    runs: Dict[str, Tuple[RunRecord, AircraftObjects]] = {}
    rows = []
    try:
        for label, config, over in RUNS:
            sc = Scenario.from_yaml(shipped_config(config), over)
            o = build(sc)                            # once: a JSBSim build identifies and loads the F-16
            rec = run_sampled(sc, airframe.run_objects(sc, objects=o))
            runs[label] = (rec, o)
            status = {"ok": "in control", "diverged": f"diverged at {rec.meta.get('departure_time', 0.0):.2f} s",
                      "failed": rec.meta.get("failure", "")}[rec.meta["status"]]
            rows.append((label, status, phase_errors(rec, phase_masks(rec, sc, o.maneuver.roll_out_start))))
    except ScenarioError as exc:
        print(f"f16_results: {exc}", file=sys.stderr)
        return 2
    mis = mismatch(*runs["F-16 ideal"])
    text = markdown(rows)
    rms = {lab: np.degrees(np.sqrt(np.mean((mis[lab] - mis["jsbsim"]) ** 2, axis=0))) for lab in ("paper", "hinges")}
    text += ("omega' mismatch along f16_smrac_ideal, RMS [deg/s^2] (p', q', r'): the paper's structure "
             + ", ".join(f"{v:.1f}" for v in rms["paper"]) + "; with the identified hinges "
             + ", ".join(f"{v:.1f}" for v in rms["hinges"]) + "\n")
    (outdir / "f16_results.md").write_text(text)
    print(text)
    for p in figures(runs, mis, outdir):
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
