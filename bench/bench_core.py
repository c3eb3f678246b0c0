"""Cost per control step (command + estimate_rates) of the SMRAC core at the aircraft's size.

Prints the core's figure beside a plain-numpy baseline: the same law written term by term with @ (no
classes, no checks, no fast path),
both measured in this run.    python bench/bench_core.py
"""

import time

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.build import build


def plain_step(x, ref, A_hat, B_hat, Am, lam, P, G1, G2, g_fn, H_fn):
    """The same law written inline (baseline)."""
    sig, om, eta = x[:3], x[3:6], x[6:8]
    J = ac.euler_J(sig); Ji = ac.euler_J_inv(sig); Jr = ac.euler_J(ref.sigma_r)
    sd = J @ om; srd = Jr @ ref.omega_r
    Jd = ac.euler_J_dot(sig, sd); Jrd = ac.euler_J_dot(ref.sigma_r, srd)
    s = sig - ref.sigma_r; s_dot = sd - srd; xe = om - ref.omega_r; y = s_dot + lam * s
    a = Ji @ (srd - lam * s); st = ref.omega_r - a
    std = ref.omega_r_dot - Ji @ (Jr @ ref.omega_r_dot + Jrd @ ref.omega_r - Jd @ a - lam * s_dot)
    phi = Ji @ (Am @ y - Jd @ (xe + st)) - Am @ xe - std
    psi = ref.omega_r_dot - H_fn(sig, om, eta) + Am @ xe + phi
    g = g_fn(sig, om, eta)
    u = np.linalg.solve(B_hat, psi - A_hat @ g)
    z = J.T @ (P @ y)
    return u, np.outer(G1 @ z, g), np.outer(G2 @ z, u)


def main():
    sc = Scenario.from_yaml("config/paper_disturbed.yaml")
    o = build(sc)
    c = o.controller.smrac
    refs = [o.maneuver.sample(t) for t in np.linspace(0, 20, 200)]
    x = o.plant.x
    N = 20000
    g_fn, H_fn = ac.make_regressor(o.nominal), ac.make_H(o.nominal)
    G = c.gains
    results = {}
    for rep in range(3):
        t0 = time.perf_counter()
        for k in range(N):
            r = refs[k % 200]
            sig, om, eta = x[:3], x[3:6], x[6:8]
            u = c.command(sig, om, eta, r.sigma_r, r.omega_r, r.omega_r_dot)
            c.estimate_rates(sig, om, eta, r.sigma_r, r.omega_r, u)
        core = (time.perf_counter() - t0) / N * 1e6
        t0 = time.perf_counter()
        for k in range(N):
            plain_step(x, refs[k % 200], c.A_hat, c.B_hat, G.Am, G.lam, G.P, G.Gamma1, G.Gamma2, g_fn, H_fn)
        plain = (time.perf_counter() - t0) / N * 1e6
        results.setdefault("core", []).append(core)
        results.setdefault("plain", []).append(plain)
    core, plain = min(results["core"]), min(results["plain"])
    print(f"n=3, p=10, {N} steps x 3 repeats (best):")
    print(f"  smrac_ros.core  command + estimate_rates : {core:7.1f} us/step   (target <= 40)")
    print(f"  plain numpy baseline, same law            : {plain:7.1f} us/step")
    print(f"  ratio core / plain                        : {core / plain:7.2f}")


if __name__ == "__main__":
    import argparse
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()   # --help; no options
    main()
