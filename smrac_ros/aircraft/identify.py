"""The F-16's nominal model in our structured form, from JSBSim's own data.

``identify [--altitude-ft 5000] [--airspeed-fps 900] [--pitch-hinges-deg A ...] [--output FILE]`` (:func:`main`,
the airplane's own tool) prints or writes it; with ``--pitch-hinges-deg``, also the hinge slopes of
``controller.pitch_terms`` (:func:`hinge_slopes`). Exit 2 for a condition that cannot be trimmed, 1 when
JSBSim or its cache cannot be used.

1. **Level trim**, our own: Newton on (alpha, elevator, throttle) for zero u', w', q' in wings-level
   flight with theta = alpha (zero flight-path angle), engine at steady state, fuel frozen.
2. **Local derivatives** about that trim, every one the 8-state model, the reference and the
   controller need, by central differences of JSBSim's accelerations (p', q', r', alpha', beta')
   with the integration suspended, each tagged with how it was obtained:
   first-order terms from one state or surface perturbed both ways; the cross terms l_beta_alpha,
   l_r_alpha, n_p_alpha from a four-point mixed difference; i1..i3 from JSBSim's inertia (Ixz
   ignored, as our H does); m_alphadot = 0 (the F-16's tables have no alpha-dot term).

The result is an ``AircraftParams`` (flight condition: the trim's V, alpha0 = theta0 = alpha_trim)
and a tag per derivative. The angle steps matter: the trim at 5,000 ft / 900 ft/s sits 0.3 deg
below the alpha = 0 breakpoint of the tables, so alpha terms change with the step (measured in
../shared/jsbsim: m_alpha 3.54 /s^2 at 1e-4 rad, 2.31 at +-1 deg). We use +-1 deg in alpha and
beta (the slope a 9-g manoeuvre sees, not the tangent at a kink) and 1e-3 rad/s, 1e-3 rad elsewhere.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from functools import lru_cache
from typing import Dict, Optional, Tuple

import numpy as np

from smrac_ros.aircraft import jsbsim_f16 as J
from smrac_ros.aircraft.model import AircraftParams, DERIVATIVES
from smrac_ros.errors import exits_on_setup_error

G0_FPS2 = 32.174
ALPHA_STEP = math.radians(1.0)
BETA_STEP = math.radians(1.0)
RATE_STEP = 1e-3
SURFACE_STEP = 1e-3
TRIM_TOL = 1e-6            # |u'|, |w'| [ft/s^2] and |q'| [rad/s^2] at the trim


class TrimError(ValueError):
    """A flight condition that cannot be trimmed (the message names the condition and what is missing)."""


@dataclass
class TrimPoint:
    altitude_ft: float
    airspeed_fps: float
    alpha: float            # rad (= theta: level)
    elevator: float         # rad
    throttle: float         # fcs/throttle-cmd-norm
    residual: Tuple[float, float, float]
    mach: float
    thrust_lbf: float

    @property
    def surfaces(self) -> np.ndarray:
        """[aileron, rudder, elevator] of the trim [rad]: the origin of the identified model's u."""
        return np.array([0.0, 0.0, self.elevator])


def _set_state(fdm, h, V, alpha, beta=0.0, theta=None, phi=0.0, p=0.0, q=0.0, r=0.0):
    fdm["ic/h-sl-ft"] = h
    fdm["ic/vt-fps"] = V
    fdm["ic/phi-rad"] = phi              # first: JSBSim refuses a new alpha while the old bank is steep
    fdm["ic/alpha-rad"] = alpha
    fdm["ic/beta-rad"] = beta
    fdm["ic/theta-rad"] = alpha if theta is None else theta
    fdm["ic/psi-true-rad"] = 0.0
    fdm["ic/p-rad_sec"] = p
    fdm["ic/q-rad_sec"] = q
    fdm["ic/r-rad_sec"] = r


def _set_controls(fdm, aileron=0.0, rudder=0.0, elevator=0.0, throttle=None):
    fdm["smrac/aileron-cmd-rad"] = aileron
    fdm["smrac/rudder-cmd-rad"] = rudder
    fdm["smrac/elevator-cmd-rad"] = elevator
    if throttle is not None:
        fdm["fcs/throttle-cmd-norm"] = throttle


def _settle(fdm) -> None:
    """Derivatives at the IC with the engine at its steady state for the throttle (no time passes)."""
    fdm.run_ic()
    prop = fdm.get_propulsion()
    prop.init_running(-1)
    prop.get_steady_state()
    fdm.run_ic()


def _jacobian(residual, z, columns: int) -> np.ndarray:
    """Central differences (+-1e-5) of ``residual`` in the first ``columns`` entries of ``z``, a column at a
    time, residual(z + dz) before residual(z - dz): each call moves the JSBSim state the next starts from."""
    jac = []
    for j in range(columns):
        dz = np.zeros(3)
        dz[j] = 1e-5
        jac.append((residual(z + dz) - residual(z - dz)) / 2e-5)
    return np.column_stack(jac)


def trim_level(fdm, altitude_ft: float, airspeed_fps: float) -> TrimPoint:
    """Wings-level, constant-altitude trim by Newton on (alpha, elevator, throttle)."""
    def residual(z):
        alpha, de, thr = z
        _set_state(fdm, altitude_ft, airspeed_fps, alpha)
        _set_controls(fdm, elevator=de, throttle=thr)
        _settle(fdm)
        return np.array([fdm["accelerations/udot-ft_sec2"], fdm["accelerations/wdot-ft_sec2"],
                         fdm["accelerations/qdot-rad_sec2"]])

    where = f"flight.altitude_ft {altitude_ft:g}, flight.airspeed_fps {airspeed_fps:g}"
    z = np.array([math.radians(2.0), math.radians(-1.0), 0.4])
    for _ in range(40):
        f0 = residual(z)
        if np.all(np.abs(f0) < TRIM_TOL):
            break
        Jac = _jacobian(residual, z, 3)
        try:
            step = np.linalg.solve(Jac, -f0)
        except np.linalg.LinAlgError:
            raise TrimError(f"{where}: level trim failed (singular Jacobian at alpha {math.degrees(z[0]):.2f} deg)") from None
        z = z + np.clip(step, [-0.05, -0.05, -0.2], [0.05, 0.05, 0.2])
        z[2] = min(max(z[2], 0.0), 1.0)
    f0 = residual(z)
    if not np.all(np.abs(f0) < 1e3 * TRIM_TOL):
        if z[2] >= 1.0:
            raise TrimError(f"{where}: cannot be trimmed level: full throttle leaves u' = {f0[0]:.2f} ft/s^2 "
                            f"(not enough thrust)")
        raise TrimError(f"{where}: level trim did not converge (residual u', w', q' = {f0.tolist()})")
    if not (-math.radians(10) < z[0] < math.radians(25)) or abs(z[1]) > J.STOCK_RANGE["elevator"]:
        raise TrimError(f"{where}: the trim (alpha {math.degrees(z[0]):.2f} deg, elevator {math.degrees(z[1]):.2f} deg) "
                        f"is outside the tables or the elevator's range")
    return TrimPoint(altitude_ft, airspeed_fps, float(z[0]), float(z[1]), float(z[2]), tuple(map(float, f0)),
                     float(fdm["velocities/mach"]), float(fdm["propulsion/engine/thrust-lbs"]))


def turn_throttle(fdm, altitude_ft: float, airspeed_fps: float, load_factor: float, level: TrimPoint) -> Tuple[float, float]:
    """Throttle and alpha of the steady level turn at ``load_factor`` (u', w', q' trimmed; lateral left free).

    The bank is acos(1/n), the body rates those of the turn rate g tan(bank) / V. Raises
    ``TrimError`` when even full throttle leaves the airplane decelerating (the engine cannot
    sustain the turn), naming the condition and the missing acceleration.
    """
    bank = math.acos(1.0 / load_factor)
    psi_dot = G0_FPS2 * math.tan(bank) / airspeed_fps
    where = (f"maneuver.load_factor {load_factor:g} at flight.altitude_ft {altitude_ft:g}, "
             f"flight.airspeed_fps {airspeed_fps:g}")

    def residual(z, thr=None):
        alpha, de, t = z if thr is None else (z[0], z[1], thr)
        th = alpha * math.cos(bank)          # a level turn: theta ~ alpha cos(bank)
        p, q, r = -psi_dot * math.sin(th), psi_dot * math.sin(bank) * math.cos(th), psi_dot * math.cos(bank) * math.cos(th)
        _set_state(fdm, altitude_ft, airspeed_fps, alpha, theta=th, phi=bank, p=p, q=q, r=r)
        _set_controls(fdm, elevator=de, throttle=t)
        _settle(fdm)
        return np.array([fdm["accelerations/udot-ft_sec2"], fdm["accelerations/wdot-ft_sec2"],
                         fdm["accelerations/qdot-rad_sec2"]])

    z = np.array([level.alpha + math.radians(8.0), level.elevator - math.radians(2.0), min(1.0, level.throttle * 2.5)])
    for _ in range(40):
        f0 = residual(z)
        if np.all(np.abs(f0) < 1e-6):
            break
        z = z + np.clip(np.linalg.solve(_jacobian(residual, z, 3), -f0), [-0.05, -0.05, -0.2], [0.05, 0.05, 0.2])
        if z[2] > 1.0:                         # past full throttle: trim alpha and elevator at 1.0
            z[2] = 1.0
            for _ in range(30):
                f2 = residual(z, 1.0)
                if np.all(np.abs(f2[1:]) < 1e-6):
                    break
                J2 = _jacobian(lambda v: residual(v, 1.0), z, 2)[1:]        # alpha, elevator on w', q'
                z[:2] = z[:2] + np.clip(np.linalg.solve(J2, -f2[1:]), -0.05, 0.05)
            f2 = residual(z, 1.0)
            if f2[0] < -1e-3:
                raise TrimError(f"{where}: the engine cannot sustain the turn: at full throttle the airplane "
                                f"decelerates by {-f2[0]:.1f} ft/s^2 (lower the load factor or the altitude)")
    return float(z[2]), float(z[0])


@lru_cache(maxsize=32)
def sustained_turn(altitude_ft: float, airspeed_fps: float, load_factor: float) -> float:
    """Throttle of the steady turn (``turn_throttle``); ``TrimError`` if the engine cannot sustain it."""
    fdm = J.new_fdm(0.01)
    return turn_throttle(fdm, altitude_ft, airspeed_fps, load_factor, trim_level(fdm, altitude_ft, airspeed_fps))[0]


@lru_cache(maxsize=32)
def identified(altitude_ft: float, airspeed_fps: float) -> "Identified":
    """``identify`` of a flight condition, once per process (0.4 s each)."""
    return identify(altitude_ft, airspeed_fps)


def _rates(fdm, trim: TrimPoint, **delta) -> np.ndarray:
    """[p', q', r', alpha', beta'] with the trim's state and controls plus ``delta``."""
    s = {"alpha": trim.alpha, "beta": 0.0, "p": 0.0, "q": 0.0, "r": 0.0}
    c = {"aileron": 0.0, "rudder": 0.0, "elevator": trim.elevator}
    for k, v in delta.items():
        (s if k in s else c)[k] += v
    _set_state(fdm, trim.altitude_ft, trim.airspeed_fps, s["alpha"], s["beta"], theta=trim.alpha,
               p=s["p"], q=s["q"], r=s["r"])
    _set_controls(fdm, c["aileron"], c["rudder"], c["elevator"], trim.throttle)
    _settle(fdm)
    return np.array([fdm["accelerations/pdot-rad_sec2"], fdm["accelerations/qdot-rad_sec2"],
                     fdm["accelerations/rdot-rad_sec2"], fdm["aero/alphadot-rad_sec"], fdm["aero/betadot-rad_sec"]])


# first-order derivatives: (name, row of [p', q', r', alpha', beta'], variable, step)
FIRST_ORDER = (("lb", 0, "beta", BETA_STEP), ("lq", 0, "q", RATE_STEP), ("lr", 0, "r", RATE_STEP),
               ("lp", 0, "p", RATE_STEP), ("lda", 0, "aileron", SURFACE_STEP), ("ldr", 0, "rudder", SURFACE_STEP),
               ("mba", 1, "alpha", ALPHA_STEP), ("mbq", 1, "q", RATE_STEP), ("mde", 1, "elevator", SURFACE_STEP),
               ("nb", 2, "beta", BETA_STEP), ("nr", 2, "r", RATE_STEP), ("np", 2, "p", RATE_STEP),
               ("nq", 2, "q", RATE_STEP), ("nda", 2, "aileron", SURFACE_STEP), ("ndr", 2, "rudder", SURFACE_STEP),
               ("za", 3, "alpha", ALPHA_STEP), ("yb", 4, "beta", BETA_STEP))
# cross terms: (name, row, first variable, step, second variable, step)
CROSS = (("lba", 0, "beta", BETA_STEP, "alpha", ALPHA_STEP), ("lra", 0, "r", RATE_STEP, "alpha", ALPHA_STEP),
         ("npa", 2, "p", RATE_STEP, "alpha", ALPHA_STEP))


@dataclass
class Identified:
    params: AircraftParams
    tags: Dict[str, str]
    trim: TrimPoint


def identify(altitude_ft: float, airspeed_fps: float, fdm=None) -> Identified:
    """Trim, then every derivative of the structured model from JSBSim (see the module docstring)."""
    fdm = fdm or J.new_fdm(0.01)
    trim = trim_level(fdm, altitude_ft, airspeed_fps)
    d: Dict[str, float] = {}
    tags: Dict[str, str] = {}
    for name, row, var, h in FIRST_ORDER:
        d[name] = float((_rates(fdm, trim, **{var: h})[row] - _rates(fdm, trim, **{var: -h})[row]) / (2 * h))
        tags[name] = f"central difference in {var}, +-{h:g}"
    for name, row, v1, h1, v2, h2 in CROSS:
        f = {(a, b): _rates(fdm, trim, **{v1: a * h1, v2: b * h2})[row] for a in (1, -1) for b in (1, -1)}
        d[name] = float((f[1, 1] - f[1, -1] - f[-1, 1] + f[-1, -1]) / (4 * h1 * h2))
        tags[name] = f"mixed central difference in {v1} and {v2}, +-{h1:g}, +-{h2:g}"
    ix, iy, iz = fdm["inertia/ixx-slugs_ft2"], fdm["inertia/iyy-slugs_ft2"], fdm["inertia/izz-slugs_ft2"]
    d["i1"], d["i2"], d["i3"] = (iz - iy) / ix, (iz - ix) / iy, (iy - ix) / iz
    for k in ("i1", "i2", "i3"):
        tags[k] = "JSBSim inertia (Ixx, Iyy, Izz; Ixz ignored, as H is)"
    d["mad"] = 0.0
    tags["mad"] = "structural: the F-16's pitching-moment tables have no alpha-dot term"
    assert set(d) == set(DERIVATIVES)
    lim = np.array([J.STOCK_RANGE[s] for s in ("aileron", "rudder", "elevator")])
    params = AircraftParams(d, airspeed=airspeed_fps, g0=G0_FPS2, alpha0=trim.alpha, theta0=trim.alpha,
                            surface_min=-lim, surface_max=lim, surface_rate=np.radians([80.0, 120.0, 60.0]),
                            name=f"F-16 {altitude_ft:g} ft {airspeed_fps:g} ft/s")
    return Identified(params, tags, trim)


HINGE_SWEEP_STEP = math.radians(0.5)


@lru_cache(maxsize=32)
def hinge_slopes(altitude_ft: float, airspeed_fps: float, breakpoints: Tuple[float, ...]) -> Tuple[Dict[str, float], Dict[str, str]]:
    """Coefficients h_k of the hinge terms max(0, alpha - alpha_k) of q' (``controller.pitch_terms``), tagged.

    q'(alpha) - q'(trim) of JSBSim, at the level trim's speed, altitude and controls, is swept in
    0.5-deg steps from 2 deg below the trim to 5 deg past the last breakpoint; with m_alpha fixed (the
    paper's linear term, already identified), the h_k are the least-squares fit of the rest:
    q' - q'_trim - m_alpha (alpha - alpha0) = sum_k h_k max(0, alpha - alpha_k). ``breakpoints``:
    absolute alpha [rad]. Keys ``m_hinge_<deg>``; each tag names the fit and its rms residual.
    """
    base = identified(altitude_ft, airspeed_fps)
    trim, fdm = base.trim, J.new_fdm(0.01)
    bps = sorted(breakpoints)
    alphas = np.arange(trim.alpha - math.radians(2.0), bps[-1] + math.radians(5.0) + 1e-9, HINGE_SWEEP_STEP)
    q0 = _rates(fdm, trim)[1]
    rest = np.array([_rates(fdm, trim, alpha=a - trim.alpha)[1] - q0 for a in alphas]) - base.params["mba"] * (alphas - trim.alpha)
    columns = np.maximum(0.0, alphas[:, None] - np.array(bps)[None, :])
    h, *_ = np.linalg.lstsq(columns, rest, rcond=None)
    rms = math.degrees(float(np.sqrt(np.mean((columns @ h - rest) ** 2))))
    names = [f"m_hinge_{math.degrees(a):g}" for a in bps]
    tag = (f"least squares on a sweep of JSBSim's q'(alpha), {math.degrees(alphas[0]):.1f} to {math.degrees(alphas[-1]):.1f} deg "
           f"in 0.5-deg steps, level trim's controls, m_alpha fixed (rms residual {rms:.2f} deg/s^2)")
    return dict(zip(names, map(float, h))), {n: tag for n in names}


def to_yaml(ident: Identified) -> str:
    import yaml
    t = ident.trim
    doc = {"flight_condition": {"altitude_ft": t.altitude_ft, "airspeed_fps": t.airspeed_fps, "mach": t.mach,
                                "alpha0_deg": math.degrees(t.alpha), "theta0_deg": math.degrees(t.alpha),
                                "trim_elevator_deg": math.degrees(t.elevator), "trim_throttle": t.throttle,
                                "trim_thrust_lbf": t.thrust_lbf, "trim_residual": list(t.residual)},
           "derivatives": {k: [ident.params[k], ident.tags[k]] for k in DERIVATIVES}}
    return yaml.safe_dump(doc, sort_keys=False)


@exits_on_setup_error("identify")
def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(prog="identify", description="The F-16's structured-model derivatives from JSBSim")
    ap.add_argument("--altitude-ft", type=float, default=5000.0)
    ap.add_argument("--airspeed-fps", type=float, default=900.0)
    ap.add_argument("--pitch-hinges-deg", type=float, nargs="+", metavar="ALPHA",
                    help="also the slopes of the hinge terms max(0, alpha - ALPHA) (controller.pitch_hinges_deg)")
    ap.add_argument("--output", help="write the YAML here (default: print it)")
    args = ap.parse_args(argv)
    try:
        text = to_yaml(identify(args.altitude_ft, args.airspeed_fps))
        if args.pitch_hinges_deg:
            import yaml
            values, tags = hinge_slopes(args.altitude_ft, args.airspeed_fps,
                                        tuple(math.radians(a) for a in sorted(set(args.pitch_hinges_deg))))
            text += yaml.safe_dump({"pitch_terms": {k: [v, tags[k]] for k, v in values.items()}}, sort_keys=False)
    except TrimError as exc:
        print(f"identify: {exc}", file=sys.stderr)
        return 2
    if args.output:
        with open(args.output, "w") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
