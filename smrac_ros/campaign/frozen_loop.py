"""Frequency-domain margins of the frozen loop at the actuators' input, for every system and law.

An adaptive loop is nonlinear and time-varying, so its frequency-domain margins hold only for the
loop frozen at an instant. At an instant t* of a member's run:

1. **The learned model is frozen**: from t* on the law's estimates stop (``estimates.retune(adapt=False)``
   where the law learns: smrac, incremental_smrac, adaptive_indi, rls_indi). A law without a learned
   model is as it is: INDI's filters and L1's predictor and piecewise-constant estimate are linear
   states of its loop, and freezing them would cut the loop itself.
2. **The sampled-data closed loop is linearised about the run from t*** (plant, actuators, sensors,
   the discrete law, everything the run flies): a pulse of size eps on input j in the period from
   t*, added to the law's command where the plant takes it (the point ``actuators.gain`` scales), once
   up and once down, and the law's commands over the next ``window`` give the Markov parameters of
   the closed loop from a disturbance d at the actuators' input to the law's command u_c:

       G[i, j, m] = (u_c,i[k* + m](+eps) - u_c,i[k* + m](-eps)) / (2 eps)        (central differences)

   Every branch starts from a copy of the loop at t* (``SampledLoop.fork``), with the sensors' draws
   of the run, so noise cancels.
3. **The loops broken at the input.** With negative feedback u_c = -L (u_c + d), G = -(I + L)^-1 L, so
   the loop broken at channel i with the others closed (MIL-F-9490D's loop at a time) is
   l_i = -G_ii / (1 + G_ii), and broken at every channel at once L = -G (I + G)^-1.
4. **Margins by python-control** on a state-space realisation of G (``eigensys_realization``, the
   eigensystem realization algorithm on the whole window, order from the Hankel singular values, less the
   noise modes on or outside the unit circle that add next to nothing to the response; it carries a slow mode
   on past the window): ``stability_margins`` on l_i's frequency response gives the
   classical gain margins up and down and the phase margin, ``disk_margins`` (balanced, skew 0) the disk
   margin of each l_i and of L, the multiloop one.

The linearisation is about the run, not an equilibrium: over the window the plant moves along its
trajectory, so the result is the loop linearised along ``window`` seconds after t*, taken as
time-invariant. ``fit`` is the realisation's error on the measured response and ``tail`` the response's
size in the window's last tenth against its peak (a slow mode the window did not see decay).
"""

from __future__ import annotations

import copy
import functools
import math
import warnings
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from smrac_ros.systems.loop import SampledLoop

# the pulse: this fraction of each input's largest command so far (at least PULSE_FLOOR)
PULSE_FRACTION, PULSE_FLOOR = 1e-4, 1e-9
WINDOW_S, WINDOW_MIN_STEPS = 3.0, 200        # the window: at least this long and this many control steps
ERA_MAX_ORDER, ERA_TOLERANCE = 60, 1e-5      # the realisation: Hankel singular values down to this fraction
# a mode on or outside the unit circle that adds less than this fraction of the response's peak over the window
# is the realisation's, not the loop's (noise and the trajectory's drift fitted at a high order): dropped
SPURIOUS_FRACTION = 1e-3
FREQUENCIES = 400                            # log-spaced from 0.1 / window to the Nyquist frequency


@dataclass
class FrozenLoop:
    """The loop frozen at ``t`` and linearised: ``G`` (m, m, M + 1), the Markov parameters from a pulse at
    the actuators' input j (unit size, held one period from t) to the law's command i, m = 0..M steps on."""

    t: float
    dt: float
    G: np.ndarray
    labels: Sequence[str]

    @property
    def omega(self) -> np.ndarray:
        """The frequency grid [rad/s]: from 0.1 / window to just below the Nyquist frequency."""
        window = (self.G.shape[2] - 1) * self.dt
        return np.geomspace(0.1 / window, 0.999 * math.pi / self.dt, FREQUENCIES)

    @property
    def tail(self) -> float:
        """The response's largest entry in the window's last tenth over its largest overall (small: the
        window held the closed loop's response; the frequency response is then the loop's)."""
        M = self.G.shape[2]
        peak = np.abs(self.G).max()
        return float(np.abs(self.G[:, :, M - max(1, M // 10):]).max() / peak) if peak > 0 else 0.0

    def realisation(self):
        """(G as a discrete-time state-space model, its order, its largest error on the measured response over
        the response's largest entry): the eigensystem realization algorithm on a Hankel matrix of the whole
        window, of the order of the Hankel singular values above ``ERA_TOLERANCE`` of the first (at most
        ``ERA_MAX_ORDER``), less its noise modes (:func:`_without_spurious_modes`). The model carries the slow
        modes on past the window."""
        import control
        M = self.G.shape[2] - 1
        h = (M - 1) // 2                                          # the Hankel matrix's block rows and columns
        _, s = control.eigensys_realization(self.G, 1, m=h, n=h)
        order = int(max(1, min(ERA_MAX_ORDER, np.sum(s > ERA_TOLERANCE * s[0]))))
        sys, _ = control.eigensys_realization(self.G, order, m=h, n=h)
        sys = control.ss(sys.A, sys.B, sys.C, sys.D, self.dt)      # the Markov parameters are per unit pulse
        sys = _without_spurious_modes(sys, M, np.abs(self.G).max())
        fit = float(np.abs(_markov(sys, M + 1) - self.G).max() / max(np.abs(self.G).max(), 1e-300))
        return sys, int(sys.nstates), fit


def _without_spurious_modes(sys, steps: int, peak: float):
    """``sys`` without the modes on or outside the unit circle whose share of the response over ``steps`` (their
    modal residue times |lambda|^steps) is below ``SPURIOUS_FRACTION`` of ``peak``: the eigensystem realization's
    noise modes (Juang and Pappa, JGCD 8(5), 1985, tell true modes from noise ones by what they contribute). The
    rest as a real modal realisation (a conjugate pair as its real 2 x 2 block)."""
    import control
    A, B, C, D = (np.asarray(v, dtype=float) for v in (sys.A, sys.B, sys.C, sys.D))
    lam, V = np.linalg.eig(A)
    Bm, Cm = np.linalg.solve(V, B), C @ V
    share = np.array([np.abs(np.outer(Cm[:, j], Bm[j, :])).max() * max(1.0, abs(lam[j])) ** steps
                      for j in range(len(lam))])
    drop = (np.abs(lam) >= 1.0) & (share < SPURIOUS_FRACTION * peak)
    if not drop.any():
        return sys
    blocks_A, blocks_B, blocks_C = [], [], []
    for j in np.flatnonzero(~drop):
        l, b, c = lam[j], Bm[j], Cm[:, j]
        if abs(l.imag) < 1e-12 * max(1.0, abs(l)):                # a real mode
            blocks_A.append(np.array([[l.real]]))
            blocks_B.append(b.real[None, :])
            blocks_C.append(c.real[:, None])
        elif l.imag > 0:                                           # a pair, once: x = (Re xi, Im xi)
            blocks_A.append(np.array([[l.real, -l.imag], [l.imag, l.real]]))
            blocks_B.append(np.vstack([b.real, b.imag]))
            blocks_C.append(np.hstack([2 * c.real[:, None], -2 * c.imag[:, None]]))
    if not blocks_A:
        return control.ss(np.zeros((0, 0)), np.zeros((0, B.shape[1])), np.zeros((C.shape[0], 0)), D, sys.dt)
    import scipy.linalg
    return control.ss(scipy.linalg.block_diag(*blocks_A), np.vstack(blocks_B), np.hstack(blocks_C), D, sys.dt)


def _markov(sys, n: int) -> np.ndarray:
    """The first ``n`` Markov parameters (outputs, inputs, n) of a discrete-time state-space model."""
    A, B, C, D = (np.asarray(v) for v in (sys.A, sys.B, sys.C, sys.D))
    out = np.empty((C.shape[0], B.shape[1], n))
    out[:, :, 0] = D
    AkB = B
    for k in range(1, n):
        out[:, :, k] = C @ AkB
        AkB = A @ AkB
    return out


def window_steps(dt: float) -> int:
    """The window's control steps at period ``dt``."""
    return max(WINDOW_MIN_STEPS, int(round(WINDOW_S / dt)))


def freeze(loop: SampledLoop) -> None:
    """Stop the law's learning from the loop's next step on (a law that learns no model is left as it is)."""
    estimates = loop.objects.controller.estimates
    retune = getattr(estimates, "retune", None)
    if retune is None:
        return
    try:
        retune(adapt=False)
    except ValueError:          # no learned model: INDI, L1, dynamic inversion
        pass


def linearise(branch: Callable[[], SampledLoop], steps: int, pulse: np.ndarray, labels: Sequence[str]) -> Optional[FrozenLoop]:
    """The closed loop frozen at an instant, from pulses of size ``pulse`` (one per input, ``labels``):
    :class:`FrozenLoop`, or None when a branch leaves control within ``steps``.

    ``branch()`` gives a new loop at the instant with its learning frozen (:func:`freeze`), every call the
    same: a copy of the run there, or the run flown again to there (a plant that cannot be copied)."""
    n_inputs = len(pulse)
    G = np.empty((n_inputs, n_inputs, steps + 1))
    t = dt = 0.0
    for j in range(n_inputs):
        commands = []
        for sign in (1.0, -1.0):
            loop = branch()
            t, dt = loop.k * loop.dt_ns * 1e-9, loop.dt_ns * 1e-9
            offset = np.zeros(n_inputs)
            offset[j] = sign * pulse[j]
            loop.input_offset = offset
            # a branch flown again from the start holds the run's rows before the instant: count from here
            start = len(loop.rows["u"])
            for _ in range(steps + 1):
                if not loop.step() and len(loop.rows["u"]) - start < steps + 1:
                    return None
            commands.append(np.array(loop.rows["u"][start:start + steps + 1]))
        G[:, j, :] = ((commands[0] - commands[1]) / (2.0 * pulse[j])).T
    return FrozenLoop(t=t, dt=dt, G=G, labels=labels)


def _classical(l_i, omega: np.ndarray) -> tuple:
    """(gain margin up [dB], gain margin down [dB], phase margin [deg]) of the loop ``l_i`` (discrete-time,
    SISO) on the grid ``omega``, by python-control's ``stability_margins`` on its frequency response; inf:
    no crossing.

    The gain margins are the nearest crossings of the negative real axis above and below 1; python-control
    finds them between grid points, so the ends of the discrete loop's axis, DC (z = 1) and the Nyquist
    frequency (z = -1), where it is real, are added from l_i(1) and l_i(-1) themselves. The phase margin
    is the smallest |phase - (-180 deg)| at a gain crossover (a loop that is
    stable only conditionally may cross below -180 deg)."""
    import control
    mag, phase, _ = l_i.frequency_response(omega)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, _w180, _wc, _ws = control.stability_margins(
            (mag, np.degrees(np.unwrap(phase)), omega), returnall=True)
    gm, pm = list(np.asarray(gm, dtype=float)), np.abs(np.asarray(pm, dtype=float))
    for z in (1.0, -1.0):
        real = complex(control.evalfr(l_i, z)).real
        if real < 0.0:
            gm.append(1.0 / -real)
    gm = np.array(gm)
    up = gm[gm > 1.0]
    down = gm[(gm < 1.0) & (gm > 0.0)]
    return (20.0 * math.log10(up.min()) if up.size else math.inf,
            -20.0 * math.log10(down.max()) if down.size else math.inf,
            float(pm.min()) if pm.size else math.inf)


def margins(frozen: FrozenLoop) -> Dict[str, float]:
    """The frozen loop's margins at the actuators' input.

    Returns
    -------
    dict
        For each input label c: ``gm_up_{c}_db``, ``gm_down_{c}_db`` and ``pm_{c}_deg`` (the loop broken at
        c, the others closed: ``stability_margins``), ``dm_{c}`` with ``dgm_{c}_db`` and ``dpm_{c}_deg``
        (its balanced disk margin); ``dm_all``, ``dgm_all_db``, ``dpm_all_deg`` (the multiloop disk margin,
        every channel at once); ``rho`` (the realised closed loop's spectral radius), ``tail`` and ``fit``
        (:class:`FrozenLoop`), ``order`` (the realisation's). A frozen loop that is unstable (rho >= 1, its
        response still as large at the window's end: ``tail`` > 0.5) has no margin: every margin is 0.
    """
    import control
    omega = frozen.omega
    sys, order, fit = frozen.realisation()
    rho = float(np.abs(np.linalg.eigvals(np.asarray(sys.A))).max())
    out: Dict[str, float] = {}
    if rho >= 1.0 and frozen.tail > 0.5:
        out = {name: 0.0 for name in margin_names(frozen.labels)}
    else:
        for i, c in enumerate(frozen.labels):
            l_i = -control.feedback(sys[i, i], 1)             # the loop broken at c, the others closed
            out[f"gm_up_{c}_db"], out[f"gm_down_{c}_db"], out[f"pm_{c}_deg"] = _classical(l_i, omega)
            out[f"dm_{c}"], out[f"dgm_{c}_db"], out[f"dpm_{c}_deg"] = (float(v) for v in control.disk_margins(l_i, omega))
        m = len(frozen.labels)
        L = -control.feedback(sys, np.eye(m))                 # broken at every channel
        out["dm_all"], out["dgm_all_db"], out["dpm_all_deg"] = (float(v) for v in control.disk_margins(L, omega))
    out.update(rho=rho, tail=frozen.tail, fit=fit, order=float(order))
    return out


def instants(duration_s: float, dt: float, count: int = 4) -> List[float]:
    """The default instants: ``count`` evenly spaced inside the run, the last a window before its end."""
    last = duration_s - window_steps(dt) * dt
    return [last * (i + 1) / count for i in range(count)] if last > 0 else []


def frozen_margins(system, sc, at_s: Sequence[float], objects=None) -> List[Optional[Dict[str, float]]]:
    """The margins (:func:`margins`) of ``sc``'s loop frozen at each of the instants ``at_s`` [s] of one run
    (:func:`frozen_loops`); None where there is no frozen loop, or its realisation is one python-control
    cannot take."""
    out: List[Optional[Dict[str, float]]] = []
    for frozen in frozen_loops(system, sc, at_s, objects):
        try:
            out.append(None if frozen is None else dict(margins(frozen), t=frozen.t))
        except (ValueError, np.linalg.LinAlgError):
            out.append(None)
    return out


def frozen_loops(system, sc, at_s: Sequence[float], objects=None) -> List[Optional[FrozenLoop]]:
    """``sc``'s loop frozen and linearised (:class:`FrozenLoop`) at each of the instants ``at_s`` [s] of one
    run; None for an instant the run does not reach in control, that leaves less than a window, where a
    pulse's branch leaves control, or where the loop is open (no command answers a pulse: saturated
    actuators).

    The run is flown once, adapting as it does; at each instant its loop is copied, frozen and
    linearised (:func:`linearise`). A plant that cannot be copied (an external simulator's instance) is flown again
    from the start for each branch instead. The pulse on input j is ``PULSE_FRACTION`` of the largest
    |u_j| so far.
    """
    loop = SampledLoop(system, sc, objects)
    dt = sc.dt_ns * 1e-9
    steps = window_steps(dt)
    out: List[Optional[FrozenLoop]] = [None] * len(at_s)
    copies = True
    for k_star, i in sorted((int(round(t / dt)), i) for i, t in enumerate(at_s)):
        while loop.k < k_star and loop.step():
            pass
        if loop.k != k_star or not loop.running or k_star + steps > loop.n_steps:
            continue
        peak = np.abs(np.array(loop.rows["u"])).max(axis=0) if loop.rows["u"] else np.zeros(len(system.input_labels))
        if copies:
            try:
                start = loop.fork()
            except (TypeError, copy.Error, AttributeError, ValueError):     # an extension type that cannot be copied
                copies = False
        if copies:
            freeze(start)
            branch = start.fork
        else:
            branch = functools.partial(_flown_to, system, sc, k_star)
        frozen = linearise(branch, steps, np.maximum(PULSE_FRACTION * peak, PULSE_FLOOR), system.input_labels)
        # a loop whose command does not answer a pulse at all is open there (its actuators saturated): no margins
        if frozen is not None and np.all(np.isfinite(frozen.G)) and np.abs(frozen.G).max() > 0.0:
            out[i] = frozen
    return out


def _flown_to(system, sc, k: int) -> SampledLoop:
    """A new run of ``sc`` flown to step ``k``, its learning frozen there."""
    loop = SampledLoop(system, sc)
    while loop.k < k and loop.step():
        pass
    freeze(loop)
    return loop


LARGER_IS_WORSE = ("rho", "tail", "fit", "order")


def margin_names(labels: Sequence[str]) -> List[str]:
    """The names :func:`margins` returns for inputs ``labels``, in its order."""
    names = []
    for c in labels:
        names += [f"gm_up_{c}_db", f"gm_down_{c}_db", f"pm_{c}_deg", f"dm_{c}", f"dgm_{c}_db", f"dpm_{c}_deg"]
    return names + ["dm_all", "dgm_all_db", "dpm_all_deg", "rho", "tail", "fit", "order"]
