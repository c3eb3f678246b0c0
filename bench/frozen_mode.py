"""Trace a frozen loop's gain margin to its mode, and hold the mode against the run flown with that gain.

    python bench/frozen_mode.py --config config/compare_actuators.yaml --law indi --members 1,3 --channel rudder
        [--direction down] [--at 4.25,8.5,12.75,17] [--db 3,6,10] [--fly 0,3,6,10,12] [--fork 4.25]
        [--max-order 60] [--window 3]

For each member and instant (default: the comparison's frozen-loop instants) the loop is frozen and
linearised as the campaign's frozen-loop margins are (``campaign.frozen_loop``), then broken at one input
channel with the others closed (l_c). It prints:
  - the channel's classical gain margin in ``--direction``;
  - the poles of l_c on or outside the unit circle, as s = ln(z) / dt [rad/s]: the modes that this channel's
    loop holds (with the channel open the loop diverges along them, so the loop needs a least gain there);
  - the closed loop's least stable pole with the channel's gain moved by each of ``--db`` (down: lowered,
    up: raised), as a growth rate and its doubling (or halving) time.
Then it flies each member in the time domain with the channel's gain moved by each of ``--fly`` dB and
prints the system's error at about ten marks and when a run ends: where the frozen loop says a mode grows, the run's
error should grow at that rate for as long as the loop stays near the instant. With ``--fork T`` the gain is
moved only from T on (the run flown to T at its own gain, then forked), once with the law learning on and once
with its learning frozen at T (``frozen_loop.freeze``): the time-domain twin of the frozen loop at T.
``--max-order`` and ``--window`` change the realisation's order cap and the window for this run, to see
whether a margin depends on them.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smrac_ros.campaign import frozen_loop  # noqa: E402
from smrac_ros.campaign.spec import CampaignSpec  # noqa: E402
from smrac_ros.scenario import Scenario  # noqa: E402
from smrac_ros.systems import run_sampled, system_of  # noqa: E402
from smrac_ros.systems.loop import SampledLoop  # noqa: E402


def floats(text: str):
    return [float(v) for v in text.split(",") if v.strip()]


def growth(z: complex, dt: float) -> complex:
    """The continuous-time rate s = ln(z) / dt of a discrete pole z."""
    return complex(np.log(complex(z))) / dt


def doubling(rate: float) -> str:
    if rate == 0.0:
        return "neither grows nor decays"
    return f"{'doubles' if rate > 0 else 'halves'} in {math.log(2.0) / abs(rate):.1f} s"


def spacing(duration: float) -> float:
    """The least of 1, 2 and 5 times a power of ten that marks a run of ``duration`` seconds at most ten times."""
    scale = 10.0 ** math.floor(math.log10(duration / 10.0))
    return next(k * scale for k in (1.0, 2.0, 5.0, 10.0) if k * scale >= duration / 10.0)


def factor(db: float, direction: str) -> float:
    """The loop's gain moved by ``db``: lowered for "down", raised for "up"."""
    return 10.0 ** ((-db if direction == "down" else db) / 20.0)


def moved(label: str, db: float, direction: str) -> str:
    return f"{label} {'-' if direction == 'down' else '+'}{db:g} dB"


def with_gain(sc: Scenario, channel: int, db: float, direction: str) -> Scenario:
    """``sc`` with the loop's gain at input ``channel`` moved by ``db``."""
    gain = [float(g) * (factor(db, direction) if j == channel else 1.0) for j, g in enumerate(sc["actuators.gain"])]
    return Scenario.from_flat(sc.values, {"actuators.gain": gain})


def error_marks(system, rec, status: str, start: float, duration: float) -> str:
    """The record's error at about ten marks from ``start`` on, and where it ended if it did not complete."""
    step = spacing(duration - start)
    marks = np.arange(start + step, float(rec.t[-1]) + 1e-9, step)
    at = [int(min(np.searchsorted(rec.t, t), len(rec.t) - 1)) for t in marks]
    ended = "" if status == "ok" else f", ended at {rec.t[-1]:.2f} s ({status})"
    return f"error [{system.error_unit}] " + " ".join(f"{t:g}s {rec.error[i]:.1f}" for t, i in zip(marks, at)) + ended


def trace_instants(system, sc, at, channel: int, direction: str, dbs) -> None:
    import control
    label = system.input_labels[channel]
    for frozen in frozen_loop.frozen_loops(system, sc, at):
        if frozen is None:
            continue
        margin = frozen_loop.margins(frozen)[f"gm_{direction}_{label}_db"]
        realised, order, fit = frozen.realisation()
        l_c = -control.feedback(realised[channel, channel], 1)     # as frozen_loop.margins breaks it
        held = [growth(z, frozen.dt) for z in np.linalg.eigvals(np.asarray(l_c.A)) if abs(z) >= 1.0]
        print(f"  t {frozen.t:5.2f} s: gain margin {direction} at {label} {margin:.2f} dB "
              f"(realisation order {order}, fit {fit:.1g}); {label} open, unstable modes s = "
              + (", ".join(f"{s.real:+.3f}{s.imag:+.3f}j" for s in held) or "none"))
        for db in dbs:
            poles = np.linalg.eigvals(np.asarray(control.feedback(factor(db, direction) * l_c, 1).A))
            s = growth(poles[np.argmax(np.abs(poles))], frozen.dt)
            print(f"      {moved(label, db, direction)}: least stable pole s = {s.real:+.3f}{s.imag:+.3f}j rad/s, "
                  f"{doubling(s.real)}")


def fly(system, sc, channel: int, direction: str, dbs) -> None:
    label = system.input_labels[channel]
    for db in dbs:
        rec = run_sampled(with_gain(sc, channel, db, direction))
        print(f"  flown with {moved(label, db, direction)}: "
              + error_marks(system, rec, rec.meta["status"], 0.0, sc.steps * sc.dt_ns * 1e-9))


class GainedPlant:
    """A plant whose input is the command times ``gain`` (per channel): the loop's gain moved from a fork on."""

    def __init__(self, plant, gain) -> None:
        self.plant, self.gain = plant, np.asarray(gain, dtype=float)

    def __getattr__(self, name):
        return getattr(self.plant, name)

    def step(self, u, dt: float):
        return self.plant.step(self.gain * np.asarray(u, dtype=float), dt)


def fly_from(system, sc, channel: int, direction: str, dbs, t_fork: float) -> None:
    """The run to ``t_fork`` at its own gain, then forked: the channel's gain moved by each of ``dbs``, the law
    learning on and frozen; the error at about ten marks after the fork."""
    label = system.input_labels[channel]
    k_fork = int(round(t_fork / (sc.dt_ns * 1e-9)))

    def flown_to_fork() -> SampledLoop:
        loop = SampledLoop(system, sc)
        while loop.k < k_fork and loop.step():
            pass
        return loop

    loop = flown_to_fork()
    if not loop.running:
        print(f"  the run does not reach {t_fork:g} s in control")
        return

    def at_fork() -> SampledLoop:
        try:
            return loop.fork()
        except (TypeError, copy.Error, AttributeError, ValueError):    # a plant that cannot be copied: fly again
            return flown_to_fork()

    for db in dbs:
        gain = [factor(db, direction) if j == channel else 1.0 for j in range(len(system.input_labels))]
        for learning in ("on", "frozen"):
            branch = at_fork()
            if learning == "frozen":
                frozen_loop.freeze(branch)
            branch.objects.plant = GainedPlant(branch.objects.plant, gain)
            while branch.step():
                pass
            print(f"  from {t_fork:g} s with {moved(label, db, direction)}, learning {learning}: "
                  + error_marks(system, branch.record(), branch.meta["status"], t_fork, sc.steps * sc.dt_ns * 1e-9))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--law", required=True)
    ap.add_argument("--members", required=True, help="comma-separated member indices")
    ap.add_argument("--channel", required=True, help="an input label of the system")
    ap.add_argument("--direction", choices=("up", "down"), default="down")
    ap.add_argument("--at", type=floats, default=None, help="instants [s] (default: the comparison's)")
    ap.add_argument("--db", type=floats, default=[3.0, 6.0, 10.0])
    ap.add_argument("--fly", type=floats, default=[0.0, 3.0, 6.0, 10.0])
    ap.add_argument("--fork", type=float, default=None, help="move the gain only from this instant on [s]")
    ap.add_argument("--max-order", type=int, default=frozen_loop.ERA_MAX_ORDER,
                    help="the realisation's largest order (default: the campaign's)")
    ap.add_argument("--window", type=float, default=frozen_loop.WINDOW_S,
                    help="the linearisation's window [s] (default: the campaign's)")
    args = ap.parse_args(argv)
    members = [int(v) for v in args.members.split(",")]
    # the realisation's settings for this run only: whether a margin depends on them
    frozen_loop.ERA_MAX_ORDER, frozen_loop.WINDOW_S = args.max_order, args.window
    base = CampaignSpec.from_yaml(args.config, runs=max(members) + 1)
    spec = base.with_overrides({"controller.law": args.law}, name=f"{base.name}.{args.law}")
    for m in members:
        sc = spec.member_scenarios([m])[0]
        system = system_of(sc)
        if args.channel not in system.input_labels:
            print(f"--channel: {args.channel!r} is not one of {system.name}'s inputs {list(system.input_labels)}")
            return 2
        channel = list(system.input_labels).index(args.channel)
        print(f"{args.law} member {m}:")
        trace_instants(system, sc, args.at or spec.frozen_at(), channel, args.direction, args.db)
        if args.fork is None:
            fly(system, sc, channel, args.direction, args.fly)
        else:
            fly_from(system, sc, channel, args.direction, args.fly, args.fork)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
