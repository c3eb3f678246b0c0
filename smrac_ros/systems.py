"""A member of the class as a plug-in: what the stack needs to know of a system, and where it is found.

A system is a :class:`System`: its labels and units (sigma, omega, eta, the input), its own scenario
keys (``fields``, each under ``<name>.``), and the three things a run is made of, built from a
scenario: the known structured model and its law, one or more plants, and a reference generator
(``build``). :func:`run_system` flies any system in the sampled-data loop every simulator here uses;
``metrics`` are the system's error definitions.

``system.name`` chooses a shipped one: ``aircraft`` (today's stack, whose nodes, batch and campaigns
are its own) or ``spacecraft`` (:mod:`smrac_ros.spacecraft`). A user's own system is a Python entry
point named in the scenario, ``system.module: package.module:factory``, whose factory returns a
``System``; nothing in this package changes for it. ``simulate`` takes any of them.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from smrac_ros.core import SmracController, SmracGains, StructuredModel
from smrac_ros.scenario import ScenarioError


class SystemPluginError(ScenarioError):
    """``system.module`` names no usable plug-in (the message says what fails; the tools exit 2)."""


@dataclass
class RunObjects:
    """What one run of a system is made of (``System.build``'s result).

    plant: ``step(u, dt) -> x`` (sigma, omega), ``eta`` (its extra measured states), ``applied``
    (what the actuators gave over the last period). reference: ``sample(t)`` with ``sigma_r``,
    ``omega_r``, ``omega_r_dot`` and ``as_vector()``. controller: ``command(x, eta, ref) -> u``,
    ``step_estimates(dt, u, applied)`` and ``estimates`` (``A_hat``, ``B_hat``); the class's own,
    :class:`ClassController`, or a baseline. x0: the plant's state at t = 0. A_true, B_true: the
    truth's parameters in the structure (for the learned model's error).
    """

    plant: Any
    reference: Any
    controller: Any
    x0: np.ndarray
    A_true: np.ndarray
    B_true: np.ndarray


@dataclass(frozen=True)
class System:
    """One member of the class (see the module docstring).

    Parameters
    ----------
    name : str
        Its name: ``system.name``, and the topics' prefix (``/<name>/state``).
    sigma_labels, omega_labels, eta_labels : tuple of str
        The state's labels, in order.
    units : dict
        ``{"sigma": ..., "omega": ..., "eta": ..., "input": ...}``.
    input_name : str
        What its input is called (``torque``, ``surfaces``): ``/controller/<input_name>``.
    input_labels : tuple of str
    build : callable
        ``build(scenario) -> RunObjects``.
    error : callable
        ``error(x, ref_vector) -> float``: the tracking error of one step in the system's own
        measure (degrees of attitude for both shipped systems), the metrics' error definition.
    fields : tuple of smrac_ros.scenario.Field
        Its own scenario keys, each starting with ``<name>.``.
    reads : tuple of str
        The class's scenario keys its ``build`` applies, beyond the stack's own
        (``smrac_ros.scenario.STACK_KEYS``) and its ``fields``: ``smrac_ros.sim.gains.GAIN_KEYS`` for
        a build that takes SMRAC's gains from ``smrac_ros.sim.gains.gains``, ``scenario.plant_substeps``
        for one whose plant reads it. Any other key set for it is refused, never ignored.
    departure : float
        A run whose error passes this (in ``error``'s units) has lost control.
    error_unit : str
        ``error``'s unit (deg, m).
    configure : callable, optional
        ``configure(system, scenario) -> System``: what depends on the scenario (``for_scenario``).
    describe : callable, optional
        ``describe(scenario) -> dict``: what a record's ``meta`` says of a run besides the loop's.
    metrics : callable, optional
        ``metrics(record) -> dict``: the system's own numbers of a run (default: ``systems.metrics``),
        with ``status`` and the keys ``metric_keys`` lists (the columns of a campaign's table).
    metric_keys : tuple of str
    write_report, print_summary : callable, optional
        ``write_report(records, names, out) -> summary`` and ``print_summary(summary, tool, out)``:
        the system's own report of runs (``report``, ``run_all``; default: the class's,
        ``smrac_ros.tools.system_report``).

    The topics of its nodes follow the labels (``smrac_ros.ros.system_topics``); sigma, omega and
    the input of length 3 also go out as ``Vector3Stamped``.
    """

    name: str
    sigma_labels: Tuple[str, ...]
    omega_labels: Tuple[str, ...]
    eta_labels: Tuple[str, ...]
    units: Dict[str, str]
    input_name: str
    input_labels: Tuple[str, ...]
    build: Callable[[Any], RunObjects]
    error: Callable[[np.ndarray, np.ndarray], float]
    fields: Tuple[Any, ...] = ()
    reads: Tuple[str, ...] = ()
    departure: float = 45.0
    error_unit: str = ""
    configure: Optional[Callable[["System", Any], "System"]] = None
    describe: Optional[Callable[[Any], Dict[str, object]]] = None
    metrics: Optional[Callable[["SystemRecord"], Dict[str, object]]] = None
    metric_keys: Tuple[str, ...] = ("peak_error", "track_rms", "final_error", "peak_input", "B_error_initial",
                                    "B_error_final")
    write_report: Optional[Callable[..., Dict[str, dict]]] = None
    print_summary: Optional[Callable[..., None]] = None

    def record_metrics(self, rec: "SystemRecord") -> Dict[str, object]:
        """The numbers of one run: ``metrics(rec)``, or the class's own (``smrac_ros.systems.metrics``)."""
        return self.metrics(rec) if self.metrics is not None else metrics(rec)

    @property
    def n(self) -> int:
        """The number of degrees of freedom (sigma's, omega's and the input's length)."""
        return len(self.sigma_labels)

    def for_scenario(self, sc) -> "System":
        """The system as ``sc`` flies it: ``configure(system, sc)`` when it has one (the spacecraft's
        wheel speeds are its eta only with wheels, its departure is ``scenario.departure_deg``)."""
        return self.configure(self, sc) if self.configure is not None else self


@dataclass
class ClassSample:
    """A reference sample of any system, rebuilt from its vector (what the nodes receive):
    sigma_r, omega_r, omega_r_dot, each of length n."""

    t: float
    sigma_r: np.ndarray
    omega_r: np.ndarray
    omega_r_dot: np.ndarray

    @classmethod
    def from_vector(cls, t: float, v, n: int) -> "ClassSample":
        v = np.asarray(v, dtype=float)
        if v.shape != (3 * n,):
            raise ValueError(f"a reference sample of {n} degrees of freedom has {3 * n} numbers, got {v.shape}")
        return cls(t, v[0:n].copy(), v[n:2 * n].copy(), v[2 * n:3 * n].copy())

    def as_vector(self) -> np.ndarray:
        return np.concatenate([self.sigma_r, self.omega_r, self.omega_r_dot])


class ClassController:
    """SMRAC on any structured model: the core law with the input limits, for a plug-in's ``build``.

    Parameters
    ----------
    model : StructuredModel
    gains : SmracGains
    A_0, B_0 : ndarray
        The known model (the estimates' start).
    u_min, u_max : array_like, optional
        Input limits.
    sample_time : float
    """

    def __init__(self, model: StructuredModel, gains: SmracGains, A_0, B_0, u_min=None, u_max=None,
                 sample_time: Optional[float] = None) -> None:
        self.smrac = SmracController(model, gains, A_0, B_0, u_min=u_min, u_max=u_max, sample_time=sample_time)
        self.n = len(B_0)

    @property
    def estimates(self) -> SmracController:
        return self.smrac

    def command(self, x, eta, ref) -> np.ndarray:
        n = self.n
        return self.smrac.command(x[0:n], x[n:2 * n], eta, ref.sigma_r, ref.omega_r, ref.omega_r_dot)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        self.smrac.step_estimates(dt, u, applied)


class ClassPlant:
    """A plant of the class itself: RK4 of sigma' = J(sigma) omega, omega' = A g + B u + H + d with the
    truth's A, B and d, ``substeps`` steps a period, the input clipped to its limits. A plug-in's
    plant when it has no other (eta: none).

    Parameters
    ----------
    model : StructuredModel
    A, B : ndarray
        The truth's parameters.
    x0 : array_like (2n,)
    d : array_like (n,), optional
    u_min, u_max : array_like (n,), optional
    substeps : int
    """

    def __init__(self, model: StructuredModel, A, B, x0, d=None, u_min=None, u_max=None, substeps: int = 4) -> None:
        self.model, self.A, self.B = model, np.asarray(A, float), np.asarray(B, float)
        self.n = self.B.shape[0]
        self.x = np.array(x0, dtype=float)
        self.d = np.zeros(self.n) if d is None else np.asarray(d, float)
        self.u_min, self.u_max = u_min, u_max
        self.substeps = int(substeps)
        self.eta = np.zeros(0)
        self.applied = np.zeros(self.n)

    def _f(self, x, u):
        n, m = self.n, self.model
        sigma, omega = x[:n], x[n:]
        return np.concatenate([m.J(sigma) @ omega, m.omega_dot(self.A, self.B, sigma, omega, self.eta, u, self.d)])

    def step(self, u, dt: float) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if self.u_min is not None:
            u = np.clip(u, self.u_min, self.u_max)
        self.applied = u
        h = dt / self.substeps
        x = self.x
        for _ in range(self.substeps):
            k1 = self._f(x, u)
            k2 = self._f(x + 0.5 * h * k1, u)
            k3 = self._f(x + 0.5 * h * k2, u)
            k4 = self._f(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        return x.copy()


@dataclass
class SystemRecord:
    """Per-step arrays of any system's run (index k is t_k = k dt_ns)."""

    t: np.ndarray
    x: np.ndarray           # (N, 2n) sigma, omega: the truth
    eta: np.ndarray         # (N, m)
    ref: np.ndarray         # (N, 3n) sigma_r, omega_r, omega_r_dot
    u: np.ndarray           # (N, n) the command
    applied: np.ndarray     # (N, n) what the actuators gave over [t_k, t_k+1)
    A_hat: np.ndarray
    B_hat: np.ndarray
    A_true: np.ndarray
    B_true: np.ndarray
    error: np.ndarray       # (N,) the system's error of each step
    meta: Dict[str, object] = field(default_factory=dict)


def run_system(system: System, sc, objects: Optional[RunObjects] = None) -> SystemRecord:
    """The sampled-data loop for any system: at t_k the law reads x_k, eta_k and r(t_k), commands
    u_k, advances its estimates with u_k and what the actuators gave, and the plant integrates
    [t_k, t_k+1] with u_k held. A run whose error passes ``system.departure``, or whose state is not
    finite, stops there with ``meta["status"] == "diverged"``."""
    o = objects if objects is not None else system.build(sc)
    n_steps, dt_ns = sc.steps, sc.dt_ns
    dt = dt_ns * 1e-9
    rows: Dict[str, list] = {k: [] for k in ("t", "x", "eta", "ref", "u", "applied", "A_hat", "B_hat", "error")}
    x, status = np.array(o.x0, dtype=float), "ok"
    for k in range(n_steps + 1):
        t = k * dt_ns * 1e-9
        r = o.reference.sample(t)
        rv = r.as_vector()
        err = system.error(x, rv) if np.all(np.isfinite(x)) else math.inf
        if not err <= system.departure:
            status = "diverged"
            break
        eta = np.asarray(o.plant.eta, dtype=float)
        u = np.asarray(o.controller.command(x, eta, r), dtype=float)
        est = o.controller.estimates
        for key, value in (("t", t), ("x", x), ("eta", eta), ("ref", rv), ("u", u), ("A_hat", est.A_hat.copy()),
                           ("B_hat", est.B_hat.copy()), ("error", err)):
            rows[key].append(value)
        if k == n_steps:
            rows["applied"].append(np.array(o.plant.applied, dtype=float))      # the last period's, repeated
            break
        x = np.asarray(o.plant.step(u, dt), dtype=float)
        applied = np.array(o.plant.applied, dtype=float)
        rows["applied"].append(applied)
        o.controller.step_estimates(dt, u, applied)
    steps = len(rows["t"])
    arrays = {k: np.array(v, dtype=float) for k, v in rows.items()}
    arrays["eta"] = arrays["eta"].reshape(steps, -1)
    meta = {"scenario": sc["scenario.name"], "system": system.name, "dt": dt, "status": status}
    meta.update(system.describe(sc) if system.describe is not None else {})
    return SystemRecord(A_true=o.A_true, B_true=o.B_true, meta=meta, **arrays)


# -- where a system is found ------------------------------------------------------------------
def _spacecraft() -> System:
    from smrac_ros.spacecraft.simulate import SYSTEM
    return SYSTEM


SHIPPED: Dict[str, Callable[[], System]] = {"spacecraft": _spacecraft}


def load_module_system(spec: str) -> System:
    """The system of ``system.module: package.module:factory`` (``SystemPluginError`` naming what fails)."""
    if ":" not in spec:
        raise SystemPluginError(f"system.module: expected 'package.module:factory', got {spec!r}")
    mod_name, attr = spec.split(":", 1)
    try:
        module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise SystemPluginError(f"system.module: cannot import {mod_name!r} ({exc})") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise SystemPluginError(f"system.module: {mod_name} has no callable {attr!r}")
    try:
        system = factory()
    except Exception as exc:            # a user's code: whatever it raises becomes one line naming it
        raise SystemPluginError(f"system.module: {spec}() failed: {type(exc).__name__}: {exc}") from None
    if not isinstance(system, System):
        raise SystemPluginError(f"system.module: {spec} returned {type(system).__name__}, not a smrac_ros.systems.System")
    for f in system.fields:
        if not f.key.startswith(system.name + "."):
            raise SystemPluginError(f"system.module: {spec}: its key {f.key!r} must start with {system.name + '.'!r}")
    return system


def system_of(sc) -> System:
    """The system a scenario flies, configured for it (``system.module`` wins over ``system.name``)."""
    if sc["system.module"]:
        return load_module_system(sc["system.module"]).for_scenario(sc)
    if sc["system.name"] not in SHIPPED:
        raise SystemPluginError(f"system.name: {sc['system.name']!r} has no generic loop here (the aircraft flies "
                           "smrac_ros.sim.sampled.run_sampled)")
    return SHIPPED[sc["system.name"]]().for_scenario(sc)


def is_generic(sc) -> bool:
    """True when ``sc`` flies in the generic loop and nodes (every system but the aircraft, whose
    stack is its own: sensors, actuators, JSBSim, its laws)."""
    return bool(sc["system.module"]) or sc["system.name"] != "aircraft"


def metrics(rec: SystemRecord, track_start: float = 0.0, final_window: float = 10.0) -> Dict[str, object]:
    """Any system's metrics on its own error: peak, RMS from ``track_start``, final (the largest
    over the last ``final_window`` s), peak input, and ``norm(B_hat - B_true)`` (Frobenius) at the start and end."""
    e, t = rec.error, rec.t
    track = t >= track_start
    last = t >= t[-1] - final_window
    return {"status": rec.meta["status"], "peak_error": float(e.max()),
            "track_rms": float(np.sqrt(np.mean(e[track] ** 2))) if track.any() else float("nan"),
            "final_error": float(e[last].max()), "peak_input": float(np.abs(rec.u).max()),
            "B_error_initial": float(np.linalg.norm(rec.B_hat[0] - rec.B_true)),
            "B_error_final": float(np.linalg.norm(rec.B_hat[-1] - rec.B_true))}
