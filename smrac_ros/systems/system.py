"""What the stack needs to know of a member of the class: :class:`System`, what a run is made of
(:class:`RunObjects`), a reference sample as the nodes carry it (:class:`ClassSample`) and a run's record
(:class:`RunRecord`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from smrac_ros.errors import ScenarioError


class SystemPluginError(ScenarioError):
    """``system.module`` names no usable plug-in (the message says what fails; the tools exit 2)."""


class PlantFailure(RuntimeError):
    """The plant cannot go on (a simulator stopped the run, a non-finite state, a limit of the system's own passed).

    The message says why; the loop and plant_node add when (``during_step``), end the run there and
    keep what was recorded.
    """

    def during_step(self, t: float) -> str:
        """The failure of the step from ``t`` [s], as the loop and plant_node report it."""
        return f"plant: in the step from t = {t:.2f} s: {self}"


@dataclass
class RunObjects:
    """What one run of a system is made of (``System.build``'s result).

    plant: ``step(u, dt) -> x`` (sigma, omega; ``PlantFailure`` when it cannot go on), ``eta`` (its
    extra measured states), ``applied`` (where the actuators are: what they gave over the last
    period), and optionally ``last_command(u, dt)`` (the actuators take the command stamped at the
    end of the run; no step follows). reference: ``sample(t)`` with ``sigma_r``, ``omega_r``,
    ``omega_r_dot`` and ``as_vector()``. controller: ``command(x, eta, ref) -> u``,
    ``step_estimates(dt, u, applied)`` (``applied`` as measured at the same instant) and
    ``estimates`` (``A_hat``, ``B_hat``), optionally ``diagnostics()`` (a vector a step);
    the class's own, :class:`ClassController`, or a baseline. x0: the plant's state at t = 0.
    A_true, B_true: the truth's parameters in the structure (for the learned model's error).
    sensors: ``measure(x, eta, applied) -> (x, eta, applied)`` as the law is given them (None: the
    truth). own: the system's own objects of the run, for its own tools (e.g. its model).
    meta: what a record's ``meta`` says of this run besides the loop's and ``System.describe``'s (what
    the system's report needs of the objects, e.g. when a phase of its reference starts). regressor_labels: the
    names of g's entries, A_hat's columns (numbered when not given).
    """

    plant: Any
    reference: Any
    controller: Any
    x0: np.ndarray
    A_true: np.ndarray
    B_true: np.ndarray
    sensors: Any = None
    own: Any = None
    meta: Dict[str, object] = field(default_factory=dict)
    regressor_labels: Tuple[str, ...] = ()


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
        What its input is called: its command's topic is ``/controller/<input_name>``.
    input_labels : tuple of str
    build : callable
        ``build(scenario) -> RunObjects``.
    error : callable
        ``error(x, ref_vector) -> float``: the tracking error of one step in the system's own
        measure (degrees of attitude for both shipped systems), the metrics' error definition.
    fields : tuple of smrac_ros.scenario.Field
        Its own scenario keys: they exist only where it flies. A plug-in's each start with ``<name>.``;
        a shipped system's may take any name the class's ``SCHEMA`` does not.
    reads : tuple of str
        The class's scenario keys its ``build`` applies, beyond the stack's own
        (``smrac_ros.scenario.STACK_KEYS``) and its ``fields``: ``smrac_ros.systems.gains.GAIN_KEYS`` for
        a build that takes SMRAC's gains from ``smrac_ros.systems.gains.gains``, ``scenario.plant_substeps``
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
    reference_extra : tuple of str
        The labels of what its reference sample's vector carries after sigma_r, omega_r and
        omega_r_dot (``as_vector()``; e.g. its trim input and reference states of its own).
    laws : tuple of str
        The ``controller.law`` values it flies (``campaign --compare`` knows these).
    rank_by : str
        The metric that ranks a campaign's worst members by default (default: the first of
        ``metric_keys``).
    run_members : callable, optional
        ``run_members(scenarios, engine) -> [{"row", "status", "trace"}]``: a campaign's members, each
        with its metrics row (``departed``, ``departure_time_s`` and ``metric_keys``), its status and
        its error trace (T, axes) sampled every ``smrac_ros.systems.loop.trace_stride`` steps;
        what a system keeps of a member its own way (default: the class's batch engine's records,
        ``System.record_metrics``).
    compare_columns : tuple of (str, str)
        The (row key, metric) pairs of its row in a comparison of laws (default: each metric as itself).
    compare_markdown : callable, optional
        ``compare_markdown(result, resilience_lines, fault_time_s) -> lines``: its comparison's table
        (default: each metric's median, 99th percentile and worst member).
    fault_cases : dict
        The fault cases ``campaign --compare`` flies, name -> scenario overrides (at
        ``smrac_ros.campaign.compare.FAULT_TIME_S``), and ``fault_metric`` the metric their rows report.
    compare_plots : tuple of (str, str)
        The (metric, axis label) pairs of a comparison's distribution figure (default: its first four metrics).
    trace_label : str
        What its campaign trace is, for the envelope figures (default: ``|<name> error| [<error_unit>]``).
    summary_metrics : tuple of str
        The metrics a campaign's summary figure shows (default: ``metric_keys``).
    frames : dict
        The ``frame_id`` of its Vector3Stamped topics: ``sigma``, ``omega``, ``omega_dot`` and ``input``
        (default ``<name>_sigma``, ``<name>_omega``, ``<name>_omega_dot`` and ``input_name``).
    applied_prefix : str
        What the state topic's layout calls the actuators' positions: ``<prefix><input label>``
        (default ``applied_``; a system may name its own).
    state_vectors : tuple of (str, str)
        Its own Vector3Stamped topics of the plant, beyond attitude and body rates: (name, frame_id),
        published as ``/<name>/<topic>``; ``state_vector_values(objects, x, eta)`` gives their three
        numbers each step, from what the sensors measured.
    reference_sample : callable, optional
        ``reference_sample(t, vector)``: a reference sample rebuilt from its vector, what its law
        takes (default: :class:`ClassSample`).
    uncertainty : str
        The sweep ``campaign --compare`` flies by default, ``KEY=v1,v2,...`` over the system's own
        uncertainty (default: none).
    backends : tuple of str
        The ``plant.backend`` values it flies: ``structured`` (its own model) and any simulator of its own.
    backend_defaults : dict
        backend -> {key: default}: defaults of its keys that depend on the plant (e.g. a simulator's own actuators).
    check_scenario : callable, optional
        ``check_scenario(values)``: raises ``ScenarioError`` naming a key when its keys do not fit together.
    hardware : str
        ``class``: the stack puts the class's actuators, sensors and faults around what ``build``
        returns, and the system reads their keys (``smrac_ros.systems.hardware``); ``own``: its
        ``build`` applies its own, with its own keys.
    write_report, print_summary : callable, optional
        ``write_report(records, names, out) -> summary`` and ``print_summary(summary, tool, out)``:
        the system's own report of runs (``report``, ``run_all``; default: the class's,
        ``smrac_ros.tools.system_report``).
    stack_plants : callable, optional
        ``stack_plants(plants) -> plant or None``: N members' plants as one for the batch engine
        (``smrac_ros.systems.batch``): ``x``, ``eta`` and ``applied`` (N, ...), ``step(u, dt)`` of every
        member, ``reset_rows(rows)``; None when these plants cannot step together. Default: the class's
        own for plants of the class (``class_parts.ClassPlants``).
    errors : callable, optional
        ``errors(X, R) -> (N,)``: ``error`` of every member at once (default: ``error`` member by member).
    reference_key : callable, optional
        ``reference_key(scenario) -> hashable``: members with equal keys fly the same reference, which a
        batch then samples once (default: every member samples its own).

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
    metrics: Optional[Callable[["RunRecord"], Dict[str, object]]] = None
    metric_keys: Tuple[str, ...] = ("peak_error", "track_rms", "final_error", "peak_input", "B_error_initial",
                                    "B_error_final", "peak_after_fault")
    reference_extra: Tuple[str, ...] = ()
    laws: Tuple[str, ...] = ("smrac", "dynamic_inversion")
    rank_by: str = ""
    run_members: Optional[Callable[..., list]] = None
    compare_columns: Tuple[Tuple[str, str], ...] = ()
    compare_markdown: Optional[Callable[..., list]] = None
    fault_cases: Dict[str, dict] = field(default_factory=dict)
    fault_metric: str = ""
    compare_plots: Tuple[Tuple[str, str], ...] = ()
    trace_label: str = ""
    summary_metrics: Tuple[str, ...] = ()
    frames: Dict[str, str] = field(default_factory=dict)
    applied_prefix: str = "applied_"
    state_vectors: Tuple[Tuple[str, str], ...] = ()
    state_vector_values: Optional[Callable[..., tuple]] = None
    reference_sample: Optional[Callable[[float, Any], Any]] = None
    uncertainty: str = ""
    backends: Tuple[str, ...] = ("structured",)
    backend_defaults: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    check_scenario: Optional[Callable[[Dict[str, Any]], None]] = None
    hardware: str = "class"
    write_report: Optional[Callable[..., Dict[str, dict]]] = None
    print_summary: Optional[Callable[..., None]] = None
    stack_plants: Optional[Callable[[Any], Any]] = None
    errors: Optional[Callable[[np.ndarray, np.ndarray], np.ndarray]] = None
    reference_key: Optional[Callable[[Any], Any]] = None

    def frame(self, what: str) -> str:
        """The ``frame_id`` of ``what`` (sigma, omega, omega_dot, input): ``frames``, else the default."""
        default = self.input_name if what == "input" else f"{self.name}_{what}"
        return self.frames.get(what, default)

    def sample_of(self, t: float, vector):
        """The reference sample of ``vector`` at ``t`` (``reference_sample``, else :class:`ClassSample`)."""
        if self.reference_sample is not None:
            return self.reference_sample(t, vector)
        return ClassSample.from_vector(t, vector, self.n)

    def diagnostic_labels(self) -> Tuple[str, ...]:
        """The labels of the class's law's own diagnostics (``class_parts.law_diagnostics``)."""
        return law_diagnostic_labels(self.omega_labels, self.input_labels)

    def faults_flown(self) -> Tuple[Dict[str, dict], str]:
        """The fault cases ``campaign --compare`` flies (name -> overrides) and the metric their rows report:
        the system's own ``fault_cases`` and ``fault_metric``; else, on the class's hardware, each input
        at 50 % effectiveness and the first one stuck, judged by the peak error after the fault
        (``peak_after_fault``, or ``fault_metric`` when the system names its own)."""
        if self.fault_cases or self.hardware != "class":
            return dict(self.fault_cases), self.fault_metric
        n = len(self.input_labels)
        cases = {f"{u} at 50%": {"faults.effectiveness": [0.5 if j == i else 1.0 for j in range(n)]}
                 for i, u in enumerate(self.input_labels)}
        cases[f"{self.input_labels[0]} stuck"] = {"faults.stuck": self.input_labels[0]}
        return cases, self.fault_metric or "peak_after_fault"

    def metric_names(self) -> Tuple[str, ...]:
        """A campaign's metric columns: ``departed``, ``departure_time_s`` and ``metric_keys``."""
        return ("departed", "departure_time_s") + tuple(self.metric_keys)

    def record_metrics(self, rec: "RunRecord") -> Dict[str, object]:
        """The numbers of one run: ``metrics(rec)``, or the class's own (``smrac_ros.systems.metrics``)."""
        return self.metrics(rec) if self.metrics is not None else metrics(rec)

    @property
    def n(self) -> int:
        """The number of degrees of freedom (sigma's, omega's and the input's length)."""
        return len(self.sigma_labels)

    def for_scenario(self, sc) -> "System":
        """The system as ``sc`` flies it: ``configure(system, sc)`` when it has one (e.g. its eta or its
        departure as the scenario's keys set them)."""
        return self.configure(self, sc) if self.configure is not None else self


def law_diagnostic_labels(omega_labels, input_labels) -> Tuple[str, ...]:
    """The labels of the class's law's diagnostics: y per axis, y^T P y, the dead-zone and projection flags,
    saturation per input, sigma_min(B_hat)."""
    return (tuple(f"y_{w}" for w in omega_labels) + ("V_y", "dead_zone_active", "projection_active")
            + tuple(f"sat_{u}" for u in input_labels) + ("sigma_min_B_hat",))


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


@dataclass
class RunRecord:
    """Per-step arrays of any system's run (index k is t_k = k dt_ns), the truth's unless said.

    ``measured`` is what the law was given at t_k (sigma, omega, eta and the actuators' positions,
    through the sensors); ``diagnostics`` the law's own signals of the step (its ``diagnostics()``;
    no columns for a law without them). ``meta``: ``status`` (ok, diverged, failed), and with it
    ``departure_time`` or ``failure`` and ``failure_time``, besides what the system describes.
    """

    t: np.ndarray
    x: np.ndarray           # (N, 2n) sigma, omega
    eta: np.ndarray         # (N, m)
    ref: np.ndarray         # (N, r) the reference sample's vector (sigma_r, omega_r, omega_r_dot first)
    u: np.ndarray           # (N, n_u) the command
    applied: np.ndarray     # (N, n_u) what the actuators gave over [t_k, t_k+1)
    A_hat: np.ndarray
    B_hat: np.ndarray
    A_true: np.ndarray
    B_true: np.ndarray
    error: np.ndarray       # (N,) the system's error of each step
    measured: np.ndarray = None     # (N, 2n + m + n_u)
    diagnostics: np.ndarray = None  # (N, d)
    meta: Dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        steps = len(self.t)
        if self.measured is None:           # a record made without sensors: the law saw the truth
            self.measured = np.concatenate([self.x.reshape(steps, -1), self.eta.reshape(steps, -1),
                                            self.applied.reshape(steps, -1)], axis=1)
        if self.diagnostics is None:
            self.diagnostics = np.zeros((steps, 0))

    @property
    def state(self) -> np.ndarray:
        """(N, 2n + m): sigma, omega and eta side by side (the whole state)."""
        return np.concatenate([self.x, self.eta], axis=1)


def metrics(rec: RunRecord, track_start: float = 0.0, final_window: float = 10.0) -> Dict[str, object]:
    """Any system's metrics on its own error: peak, RMS from ``track_start``, final (the largest
    over the last ``final_window`` s), peak input, ``norm(B_hat - B_true)`` (Frobenius) at the start and
    end, and the peak from an in-flight fault on (``meta["fault_time"]``; NaN without one)."""
    e, t = rec.error, rec.t
    track = t >= track_start
    last = t >= t[-1] - final_window
    after = t >= rec.meta.get("fault_time", math.inf)
    return {"status": rec.meta["status"], "peak_error": float(e.max()),
            "track_rms": float(np.sqrt(np.mean(e[track] ** 2))) if track.any() else float("nan"),
            "final_error": float(e[last].max()), "peak_input": float(np.abs(rec.u).max()),
            "B_error_initial": float(np.linalg.norm(rec.B_hat[0] - rec.B_true)),
            "B_error_final": float(np.linalg.norm(rec.B_hat[-1] - rec.B_true)),
            "peak_after_fault": float(e[after].max()) if after.any() else math.nan}
