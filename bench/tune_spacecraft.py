"""The written tuning procedure of the spacecraft's laws: SMRAC, Basilisk's own and the class's, for one bandwidth.

    python bench/tune_spacecraft.py [--seeds 1000-1009] [--config spacecraft_disturbed.yaml] [--workers 2]
                                    [--laws smrac,mrp_feedback,mrp_steering,indi,l1,incremental_smrac,
                                            adaptive_indi,rls_indi] [--output MD [--resume]]

1. Case: ``config/spacecraft_disturbed.yaml`` (30 % inertia error with products of inertia, Basilisk's
   example torque 0.25 / -0.25 / 0.1 N m, 8.7 deg initial error, the slew and the rotating frame, the
   1 N m torquer), perturbation seeds 1000-1009. No comparison evaluates those seeds. Flown on our RK4
   plant (``plant.backend: structured``), which equals Basilisk's hub step for step
   (``test/test_spacecraft_basilisk.py``).
2. The design bandwidth is SMRAC's: A_m = -a I and lambda = a with a = 0.1 rad/s, so that with exact
   parameters s'' + 2 a s' + a^2 s = 0 (critically damped, omega_n = a).
3. Basilisk's laws at the same bandwidth. mrpFeedback's L = -K sigma - P delta_omega + ... gives, for
   small errors (sigma ~ Phi / 4, delta_omega ~ 4 sigma'), sigma'' + (P / I) sigma' + (K / 4I) sigma = 0:
   K = 4 lambda a I_max and P = (lambda + a) I_max, I_max the known inertia's largest principal moment
   (the gains are scalars). mrpSteering commands delta_omega = -K1 sigma (- K3 sigma^3): K1 = 4 lambda,
   K3 and omega_max as Basilisk's example; its rate servo P = m (lambda + a) I_max, m from the grid
   (the inner rate loop must be faster than the outer: at P = a I_max it ends degrees off).
4. Grids, each law's free gains only:
   - SMRAC: Gamma1 {0.03, 0.1, 0.3, 1, 3} x Gamma2 {1e-4, 1e-3, 1e-2, 0.1, 0.3} (a first grid,
     Gamma1 0.01-1 x Gamma2 1e-4-1e-2, picked its corner 0.3 / 1e-2, and a second its corner 1 / 0.1:
     both edges were extended; Gamma1 0.01 scored worst and was dropped);
   - mrpFeedback: Ki {3e-5, 1e-4, 3e-4, 1e-3}, its integral limit Basilisk's 2 / Ki x 0.1 (tighter
     limits, 0.5 and 2, clip the integral the 0.25 N m disturbance needs: degrees of final error);
   - mrpSteering + rateServoFullNonlinear: the servo's m {1, 2, 4, 8, 16} x Ki {1, 3, 10, 30, 100, 300}
     (a first grid, m 1-4 x Ki 0.3-10, picked its corner, and so did a second with Ki 30: both edges
     were extended; Ki 0.3 never kept every seed within 0.05 deg and was dropped), its integral
     limit 1000 (Basilisk's 2 / Ki x 0.1 caps the integral torque at 0.2 N m, below the disturbance).
     With the wheels (``--config spacecraft_disturbed_wheels.yaml``; the laws wheel-aware) the pick sat
     on m = 16, and the grid goes on to m = 32 (``--resume`` flew only the new column).
   - The class's laws fly SMRAC's outer loop (its A_m and lambda: the same bandwidth by construction) and
     tune their inner law alone, as on the aircraft (``bench/tune_laws.py``), on grids scaled to the
     10-Hz control period (the aircraft's values, made for 100 Hz, are past this one's Nyquist frequency):
     INDI's synchronised filters' natural frequency {0.5, 1, 2, 4, 8, 16} rad/s (damping 0.7; 16 rad/s is
     omega_n T = 1.6, the aircraft's pick); L1's predictor pole {0.03, 0.1, 0.3, 1} by its filter's
     bandwidth {0.3, 1, 3, 10} rad/s; the three that learn B fly INDI's pick of the filters (``--indi-filter``,
     else this run's INDI pick) and tune their estimator: the incremental SMRAC's fit filter
     {0.1, 0.3, 1, 3} rad/s by its forgetting {0.99, 0.995, 0.998, 0.999}, the LMS step of
     ``adaptive_indi`` {0.001, 0.003, 0.01, 0.03, 0.1}, the forgetting of ``rls_indi``
     {0.999, 0.9995, 0.9999, 0.99995}. A pick on a grid's edge extends that axis once (``--resume`` flies only
     the new settings): L1's pole to 0.003 and 0.01, the incremental SMRAC's filter to 10 rad/s and its
     forgetting to 0.98, the LMS step to 0.3 and 1.
5. Score: the median over the seeds of the RMS attitude error over the tracking phase, infinite if a seed
   loses control or ends above 0.05 deg (the last 10 s). The lowest score wins; within 1 % the smaller
   gains do (less adaptation, less integral action).

Prints every setting's score and each law's pick. The shipped configs carry the picks; Basilisk's
example gains (K 3.5, P 30, Ki 0.0002; K1 0.05, K3 0.75, omega_max 1 deg/s, servo Ki 5, P 150) are
flown beside them as found, untuned.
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

from smrac_ros.scenario import Scenario, shipped_config  # noqa: E402
from smrac_ros.spacecraft.simulate import metrics, run  # noqa: E402

FINAL_MAX_DEG = 0.05
TIE = 0.01


def matched_gains(sc: Scenario) -> dict:
    """Basilisk's laws' gains at SMRAC's bandwidth (step 3 of the procedure)."""
    a, lam = -float(sc["controller.Am_diag"][0]), float(sc["controller.lam"])
    I_max = float(np.linalg.eigvalsh(np.reshape(sc["spacecraft.inertia"], (3, 3))).max())
    return {"mrp_feedback": {"controller.mrp_K": 4.0 * lam * a * I_max, "controller.mrp_P": (lam + a) * I_max},
            "mrp_steering": {"controller.mrp_K1": 4.0 * lam, "controller.servo_P": (lam + a) * I_max,
                             "controller.servo_integral_limit": 1000.0}}


def _servo_multiples(sc: Scenario) -> tuple:
    """The rate servo's m: with the wheels the pick sat on m = 16, so their grid goes on to 32."""
    return (1.0, 2.0, 4.0, 8.0, 16.0) + ((32.0,) if sc["spacecraft.wheels"] else ())


def _shown(setting: dict) -> str:
    return str({k.split(".")[1]: (v[0] if isinstance(v, list) else v) for k, v in setting.items() if k != "controller.law"})


def _previous_rows(path) -> dict:
    """{(law, setting): row} of an earlier --output (the pick's bold removed): what --resume keeps."""
    rows = {}
    if path and Path(path).exists():
        for ln in Path(path).read_text().splitlines()[4:]:
            if ln.startswith("| "):
                law = ln.split("|")[1].strip(" *")
                rows[(law, ln.split("|")[2].strip())] = ln.replace(f"| **{law}** |", f"| {law} |", 1)
    return rows


CLASS_LAWS = ("indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi")
INDI_FILTERS = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)


def grids(sc: Scenario, indi_filter: float = 0.0) -> dict:
    """Every law's settings (step 4); ``indi_filter``: INDI's pick, which the laws that learn B fly."""
    m = matched_gains(sc)
    indi = {"controller.indi_filter_rad_s": indi_filter or sc["controller.indi_filter_rad_s"]}
    return {
        "smrac": [{"controller.Gamma1_diag": [g1] * 3, "controller.Gamma2_diag": [g2] * 3}
                  for g1 in (0.03, 0.1, 0.3, 1.0, 3.0) for g2 in (1e-4, 1e-3, 1e-2, 0.1, 0.3)],
        "mrp_feedback": [dict(m["mrp_feedback"], **{"controller.law": "mrp_feedback", "controller.mrp_Ki": ki})
                         for ki in (3e-5, 1e-4, 3e-4, 1e-3)],
        "mrp_steering": [dict(m["mrp_steering"], **{"controller.law": "mrp_steering", "controller.servo_Ki": ki,
                                                    "controller.servo_P": mult * m["mrp_steering"]["controller.servo_P"]})
                         for mult in _servo_multiples(sc) for ki in (1.0, 3.0, 10.0, 30.0, 100.0, 300.0)],
        "indi": [{"controller.law": "indi", "controller.indi_filter_rad_s": w} for w in INDI_FILTERS],
        "l1": [{"controller.law": "l1", "controller.l1_predictor_pole_rad_s": a, "controller.l1_bandwidth_rad_s": wc}
               for a in (0.003, 0.01, 0.03, 0.1, 0.3, 1.0) for wc in (0.3, 1.0, 3.0, 10.0)],
        "incremental_smrac": [dict(indi, **{"controller.law": "incremental_smrac", "controller.rls_filter_rad_s": w,
                                            "controller.rls_forgetting": f})
                              for w in (0.1, 0.3, 1.0, 3.0, 10.0) for f in (0.98, 0.99, 0.995, 0.998, 0.999)],
        "adaptive_indi": [dict(indi, **{"controller.law": "adaptive_indi", "controller.lms_gain": mu})
                          for mu in (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)],
        "rls_indi": [dict(indi, **{"controller.law": "rls_indi", "controller.rls_indi_forgetting": f})
                     for f in (0.999, 0.9995, 0.9999, 0.99995)],
    }


def _one(job):
    config, over = job
    return metrics(run(Scenario.from_yaml(config, over)))


def score(results) -> float:
    if any(r["status"] != "ok" or r["final_error_deg"] > FINAL_MAX_DEG for r in results):
        return float("inf")
    return float(np.median([r["track_rms_deg"] for r in results]))


def _size(setting: dict) -> float:
    return sum(float(np.sum(v)) for k, v in setting.items() if k != "controller.law" and not isinstance(v, str))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="1000-1009")
    ap.add_argument("--config", default="spacecraft_disturbed.yaml")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--laws", default="smrac,mrp_feedback,mrp_steering," + ",".join(CLASS_LAWS))
    ap.add_argument("--indi-filter", type=float, default=0.0, help="INDI's pick [rad/s] for the laws that learn B "
                    "(default: this run's INDI pick, else the config's)")
    ap.add_argument("--output", help="also write every setting's score and the picks here (Markdown)")
    ap.add_argument("--resume", action="store_true", help="with --output: fly only the settings it has no row "
                    "for (a grid extended at an edge), keep its rows for the others, pick over all")
    args = ap.parse_args(argv)
    previous = _previous_rows(args.output) if args.resume else {}
    lo, hi = (int(v) for v in args.seeds.split("-"))
    seeds = range(lo, hi + 1)
    config = shipped_config(args.config)
    base = Scenario.from_yaml(config)
    t0 = time.time()
    md = [f"`python bench/tune_spacecraft.py` on {args.config}, seeds {args.seeds}: the median tracking RMS "
          f"[deg] of each setting (inf: a seed lost control or ended above {FINAL_MAX_DEG} deg), the pick in bold.", "",
          "| law | setting | median tracking RMS | worst | final, worst | peak torque [N m] |", "|---|---|---:|---:|---:|---:|"]
    indi_filter = args.indi_filter
    for law in args.laws.split(","):
        settings = grids(base, indi_filter)[law]
        todo = [s for s in settings if (law, _shown(s)) not in previous]
        jobs = [(config, dict(s, **{"perturbation.seed": seed, "plant.backend": "structured"}))
                for s in todo for seed in seeds]
        with ProcessPoolExecutor(args.workers) as ex:
            flat = list(ex.map(_one, jobs))
        scores = []
        for s in settings:
            shown = _shown(s)
            if (law, shown) in previous:            # --resume: flown before, its row as it was
                md.append(previous[(law, shown)])
                scores.append(float(md[-1].split("|")[3]))
                continue
            j = todo.index(s)
            res = flat[j * len(seeds):(j + 1) * len(seeds)]
            scores.append(score(res))
            print(f"{law:13s} {shown}  median track RMS {scores[-1]:.5f} deg  "
                  f"(worst {max(r['track_rms_deg'] for r in res):.5f}, final max {max(r['final_error_deg'] for r in res):.5f}, "
                  f"peak torque {max(r['peak_torque_nm'] for r in res):.3f} N m)", flush=True)
            md.append(f"| {law} | {shown} | {scores[-1]:.5f} | {max(r['track_rms_deg'] for r in res):.5f} | "
                      f"{max(r['final_error_deg'] for r in res):.5f} | {max(r['peak_torque_nm'] for r in res):.3f} |")
        best = min(scores)
        tied = [i for i, v in enumerate(scores) if v <= best * (1 + TIE)]
        pick = min(tied, key=lambda i: _size(settings[i]))
        first = len(md) - len(settings)
        md[first + pick] = md[first + pick].replace(f"| {law} |", f"| **{law}** |", 1)
        print(f"PICK {law}: {settings[pick]}  score {scores[pick]:.5f} deg ({len(tied)} within {TIE:.0%})", flush=True)
        if law == "indi" and not args.indi_filter:
            indi_filter = settings[pick]["controller.indi_filter_rad_s"]
    print(f"wall {time.time() - t0:.0f} s")
    if args.output:
        out = Path(args.output)
        if out.exists():        # keep the rows of the laws not run this time (--laws a subset)
            run_laws = set(args.laws.split(","))
            kept = [ln for ln in out.read_text().splitlines()[4:]
                    if ln.startswith("| ") and ln.split("|")[1].strip(" *") not in run_laws]
            md = md[:4] + sorted(kept + md[4:], key=lambda ln: list(grids(base)).index(ln.split("|")[1].strip(" *")))
        out.write_text("\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
