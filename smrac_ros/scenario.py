"""The scenario: one YAML file, read by the in-process simulators and, as ROS parameters, by every node.

File format (a standard ROS 2 parameters file, so ``--ros-args --params-file`` reads it)::

    /**:
      ros__parameters:
        scenario: {name: paper_disturbed}
        perturbation: {fraction: 0.3, seed: 1}
        ...

Nested keys are flattened with dots ("perturbation.fraction"), as ROS does. ``SCHEMA`` lists the
class's keys, every system's, with their type, default, range and description; the system flown adds
its own (``System.fields``, :func:`fields_of`), and the nodes declare their parameters from both.
Nothing runs on a half-valid file: every problem raises ``ScenarioError`` naming the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, Optional, Tuple

import yaml

from smrac_ros.errors import ScenarioError      # noqa: F401  (raised here; every tool catches it from here)


@dataclass(frozen=True)
class Field:
    key: str
    kind: str                    # "float", "int", "bool", "str", "floats"
    default: Any
    description: str
    low: Optional[float] = None  # inclusive bounds (for floats: every element)
    high: Optional[float] = None
    length: Optional[int] = None  # for "floats"; None: any length
    choices: Optional[Tuple[str, ...]] = None
    # the value that flew before the key existed, where that is not its default: a stored campaign that
    # predates the key counts at it (``campaign.store.campaign_differences``)
    before: Any = None


# The class's keys, every system's: the stack's own (STACK_KEYS), the gains of SMRAC, the class's
# actuators, sensors, faults and laws. A system's own keys are its ``System.fields``: they exist only where
# it flies (a shipped system's in its own package).
SCHEMA: Tuple[Field, ...] = (
    Field("system.name", "str", "aircraft", "The member of the class flown: a shipped system "
          "(smrac_ros.systems.registry.SHIPPED) or the name of the plug-in system.module loads"),
    Field("system.module", "str", "", "A user's own system: package.module:factory, a callable returning a "
          "smrac_ros.systems.System (its own keys under <name>.); empty: the shipped system.name"),
    Field("scenario.name", "str", "custom", "Label carried into recordings and reports"),
    Field("scenario.duration", "float", 20.0, "Simulated time [s]", 0.01, 36000.0),
    Field("scenario.control_rate_hz", "float", 100.0, "Controller rate; the plant steps at the same rate [Hz]", 1.0, 10000.0),
    Field("scenario.plant_substeps", "int", 4, "RK4 substeps of the plant per control period", 1, 1000),
    Field("scenario.departure_deg", "float", 45.0, "Loss of control: an attitude error beyond this ends the run "
          "as diverged [deg]", 1.0, 180.0),
    Field("plant.real_time_factor", "float", 0.0, "0: lockstep (the plant steps on each command); > 0: the plant "
          "runs free, paced at this multiple of real time, with the latest command (run_all --real-time)", 0.0, 1000.0),
    Field("plant.backend", "str", "structured", "The plant flown: structured (the system's own model of the class, "
          "its truth perturbed), or another simulator the system offers (System.backends)"),
    Field("reference.mode", "str", "lockstep", "lockstep: a sample for each /clock tick of our plant; timer: on a "
          "timer at scenario.control_rate_hz on the node's ROS clock", choices=("lockstep", "timer")),
    Field("actuators.bandwidth_rad_s", "float", 0.0, "First-order lag of every input channel, in front of the rate and "
          "position limits [rad/s]; 0 = instantaneous", 0.0, 1e4),
    Field("actuators.delay_steps", "int", 0, "Pure transport delay of the command, in front of the lag "
          "[control steps]", 0, 10000),
    Field("actuators.delay_fraction", "float", 0.0, "A fraction of a control step more of transport delay, on top of "
          "actuators.delay_steps: the command is the linear interpolation of the two it falls between (the "
          "first-order fractional delay, exact in each period's mean)", 0.0, 0.999999),
    Field("actuators.min", "floats", [], "Position limits of the inputs, one per channel or one for all, in "
          "the system's input units; empty = none (a system may name them its own way)",
          -1e12, 1e12),
    Field("actuators.max", "floats", [], "Upper position limits, as actuators.min", -1e12, 1e12),
    Field("actuators.rate", "floats", [], "Rate limits of the inputs [input unit/s], as actuators.min; 0 = none",
          0.0, 1e12),
    Field("actuators.gain", "floats", [1.0, 1.0, 1.0], "The loop's gain at each actuator's input, one per input "
          "channel: the actuator is commanded this times the law's command (in front of the delay, the lag and the "
          "limits; what the gain margins scale); 1 = none", 0.01, 100.0),
    Field("sensors.noise_sigma", "floats", [0.0], "White noise on the measured sigma, rms per sample, one for the "
          "group or one per channel, in the system's units (a system may name them its own way)",
          0.0, 1e12),
    Field("sensors.noise_omega", "floats", [0.0], "White noise on the measured omega, as sensors.noise_sigma",
          0.0, 1e12),
    Field("sensors.noise_eta", "floats", [0.0], "White noise on the measured eta, as sensors.noise_sigma", 0.0, 1e12),
    Field("sensors.noise_input", "floats", [0.0], "White noise on the measured actuator positions, as "
          "sensors.noise_sigma", 0.0, 1e12),
    Field("sensors.bias_sigma", "floats", [0.0], "Constant bias of the measured sigma, as sensors.noise_sigma",
          -1e12, 1e12),
    Field("sensors.bias_omega", "floats", [0.0], "Constant bias of the measured omega", -1e12, 1e12),
    Field("sensors.bias_eta", "floats", [0.0], "Constant bias of the measured eta", -1e12, 1e12),
    Field("sensors.latency_steps", "int", 0, "What the controller sees is this many control steps old (a "
          "sensor-side delay, which no law sees in its measured input positions) [control steps]", 0, 10000),
    Field("sensors.seed", "int", 0, "Seed of the sensor noise (the same draws under every law)", 0, 2**31 - 1),
    Field("faults.time_s", "float", 6.0, "When the faults below happen [s]",
          0.0, 36000.0),
    Field("faults.effectiveness", "floats", [1.0, 1.0, 1.0], "Fraction of each input's effect left after "
          "faults.time_s, one per input channel: the plant gets the "
          "actuator's position times it, while the measured "
          "positions stay what the actuator did; 1 = no fault", 0.0, 1.0),
    Field("faults.stuck", "str", "none", "An input (one of the system's input labels) frozen "
          "where it is at faults.time_s"),
    Field("faults.parameters_fraction", "float", 0.0, "Damage at faults.time_s (a system may name it "
          "its own way): every nonzero entry of the truth's A and B times "
          "(1 + fraction U(-1,1)), drawn from faults.seed; 0 = none", 0.0, 0.95),
    Field("faults.seed", "int", 2, "Seed of the faults.parameters_fraction draw", 0, 2**31 - 1),
    Field("controller.law", "str", "smrac", "The inner law on SMRAC's outer loop: smrac (the paper's); indi "
          "(incremental NDI: filtered rate derivative and input positions, B of the known model); l1 (L1 adaptive "
          "augmentation of dynamic inversion); dynamic_inversion (SMRAC with adaptation off, as controller.adapt "
          "false); incremental_smrac (INDI's inner law with B_hat from a least-squares fit of the structured "
          "model to the filtered measurements: controller.rls_*); adaptive_indi and rls_indi (INDI with B_hat "
          "learned from the filters' increments, by normalised LMS with its clamp: controller.lms_gain, or by "
          "least squares with forgetting: controller.rls_indi_forgetting; both boxed by controller.rls_box_fraction); "
          "a system may add laws of its own (System.laws)"),
    Field("controller.indi_filter_rad_s", "float", 160.0, "INDI: natural frequency of the synchronised "
          "second-order filters on omega and the actuator positions (bench/tune_laws.py's pick) "
          "[rad/s]", 0.01, 1e4),
    Field("controller.indi_filter_damping", "float", 0.7, "INDI: damping ratio of those filters", 0.1, 2.0),
    Field("controller.indi_inputs", "str", "measured", "The laws on INDI's inner law: the actuator positions from "
          "the sensors (measured), or from the law's own copy of the scenario's actuators driven by its commands "
          "(model: a system without position sensors; a system may name it its own way)", choices=("measured", "model")),
    Field("controller.rls_filter_rad_s", "float", 10.0, "incremental_smrac: natural frequency of the "
          "second-order filter on every signal of the model fit (rates, g, H, inputs; bench/tune_laws.py's "
          "pick) [rad/s]", 0.01, 1e4),
    Field("controller.rls_forgetting", "float", 0.999, "incremental_smrac: the fit's forgetting factor per "
          "control step (memory about dt / (1 - factor): 10 s at 100 Hz; bench/tune_laws.py's pick)", 0.5, 1.0),
    Field("controller.rls_prior_fraction", "float", 0.3, "incremental_smrac and rls_indi: the fit's prior, how far (a "
          "fraction of each entry) the known model may be off", 1e-3, 10.0),
    Field("controller.rls_box_fraction", "float", 0.8, "incremental_smrac, adaptive_indi, rls_indi: B_hat stays "
          "within B_0 +- this "
          "fraction of |B_0| (below 1, no entry changes sign)", 0.0, 0.99),
    Field("controller.lms_gain", "float", 0.01, "adaptive_indi: the normalised LMS step mu of B_hat on the "
          "filters' increments (stable in (0, 2); bench/tune_laws.py's pick)", 1e-4, 1.99),
    Field("controller.lms_filter_rad_s", "float", 20.0, "adaptive_indi: natural frequency of the estimator's own "
          "synchronised second-order filters on omega and the actuator positions, whose increments B_hat is "
          "learned from (0: INDI's own pair, Smeur's form; bench/tune_laws.py's pick) [rad/s]", 0.0, 1e4, before=0.0),
    Field("controller.rls_indi_filter_rad_s", "float", 40.0, "rls_indi: the same filters of its least squares (0: "
          "INDI's own pair; bench/tune_laws.py's pick) [rad/s]", 0.0, 1e4, before=0.0),
    Field("controller.rls_indi_forgetting", "float", 0.998, "rls_indi: the forgetting factor per control step of "
          "B_hat's least squares on the filters' increments (bench/tune_laws.py's pick)", 0.5, 1.0),
    Field("controller.l1_bandwidth_rad_s", "float", 40.0, "L1: bandwidth w_c of the low-pass filter C(s) on the "
          "adaptive part; 40 is safe with any actuator; bench/tune_laws.py's pick, 160, "
          "loses control with an instantaneous actuator and the measured-input predictor [rad/s]",
          0.01, 1e4),
    Field("controller.l1_predictor_pole_rad_s", "float", 3.0, "L1: pole a of the state predictor "
          "omega_hat' = -a (omega_hat - omega) + ...; with piecewise-constant adaptation sigma_hat settles at "
          "e^(-a T) of a constant uncertainty, so a T << 1 (bench/tune_laws.py's pick) [rad/s]", 0.001, 1e5),
    Field("controller.l1_predictor_input", "str", "measured", "L1: what drives the predictor's B0 delta: the "
          "measured input positions, or the command (the classic form)", choices=("measured", "command")),
    Field("controller.Am_diag", "floats", [-6.0, -6.0, -6.0], "Diagonal of the Hurwitz A_m", -1e4, 0.0, None),
    Field("controller.lam", "float", 2.0, "lambda of y = s' + lambda s", 1e-6, 1e4),
    Field("controller.R_diag", "floats", [1.0, 1.0, 1.0], "Diagonal of R in P A_m + A_m^T P = -R", 1e-12, 1e12, None),
    Field("controller.Gamma1_diag", "floats", [1000.0, 1000.0, 1000.0], "Diagonal of Gamma1 (Eq. 21)", 1e-12, 1e12, None),
    Field("controller.Gamma2_diag", "floats", [1e4, 1e4, 1e4], "Diagonal of Gamma2 (Eq. 22)", 1e-12, 1e12, None),
    Field("controller.adapt", "bool", True, "Adaptation on (False: the dynamic-inversion baseline)"),
    Field("controller.nu", "float", 0.0, "Fixed-nu leakage (Eqs. 24-25)", 0.0, 1e3),
    Field("controller.dead_zone", "floats", [0.0, 0.0, 0.0], "Dead-zone half-widths y_dz^0 (Eq. 32) [rad/s]", 0.0, 10.0, None),
    Field("controller.b_floor", "float", 0.0, "B_hat projection floor eps in (0,1); 0 = off", 0.0, 0.999),
    Field("controller.propagate_inverse", "bool", False, "Propagate M = B_hat^-1 instead of solving"),
    Field("controller.mode", "str", "lockstep", "lockstep: act on the exact-stamp join of our plant's steps; timer: "
          "act at scenario.control_rate_hz on the node's ROS clock with the latest inputs", choices=("lockstep", "timer")),
    Field("controller.managed", "bool", False, "Start unconfigured and wait for lifecycle transitions "
          "(ros2 lifecycle set); false: configure and activate at start"),
    Field("controller.max_input_age_s", "float", 0.05, "Timer mode: inputs older than this are stale (estimates "
          "frozen, inputs held, diagnostics ERROR) [s]", 1e-4, 3600.0),
    Field("controller.initial_estimates_file", "str", "", "Start from the A_hat, B_hat saved in this YAML "
          "(~/save_estimates) instead of the nominal model; empty = nominal"),
    Field("controller.save_estimates_file", "str", "estimates.yaml", "Where ~/save_estimates writes A_hat, B_hat "
          "(relative to the node's working directory)"),
    Field("controller.hedge", "bool", False, "Pseudo-control hedging: adapt on the error the actuator shortfall did "
          "not cause, regress on the measured input positions"),
    Field("controller.e_mod", "float", 0.0, "e-modification: leakage e_mod |y| (Theta_hat - Theta_0)", 0.0, 1e4),
    Field("controller.normalize", "float", 0.0, "Normalised law: rates / (1 + kappa (|g|^2 + |u|^2)); 0 = off", 0.0, 1e6),
    Field("controller.box_fraction", "float", 0.0, "Projection bounds: adapted entries within Theta_0 +- fraction "
          "|Theta_0|; 0 = off", 0.0, 100.0),
    Field("controller.filter_bandwidth_rad_s", "float", 0.0, "Low-pass filter on the adaptive part of the command "
          "[rad/s]; 0 = off", 0.0, 1e4),
    Field("ros.expected_recorders", "int", 0, "Recorders every publisher waits for before the run starts", 0, 16),
    Field("ros.watchdog_s", "float", 10.0, "Wall-clock seconds without a peer's message before failing", 0.1, 3600.0),
    Field("ros.startup_timeout_s", "float", 60.0, "Wall-clock seconds to wait for the peers at startup (discovery) "
          "before failing", 1.0, 3600.0),
)
FIELDS: Dict[str, Field] = {f.key: f for f in SCHEMA}
# What the stack itself reads for every system (the loop, the nodes, run_all, the recorder): the rest of
# a system's keys are the ones its ``System.reads`` and ``System.fields`` name. A key a system does not
# read is refused when it is set to anything but its default (``unread_keys``): never silently ignored.
STACK_KEYS = ("system.name", "system.module", "scenario.name", "scenario.duration", "scenario.control_rate_hz",
              "plant.backend", "plant.real_time_factor", "reference.mode", "controller.mode", "controller.law",
              "ros.expected_recorders", "ros.watchdog_s", "ros.startup_timeout_s",
              # the controller node's own, for every system: lifecycle, timer mode's staleness, ~/save_estimates
              "controller.managed", "controller.max_input_age_s", "controller.save_estimates_file")
# the gains and faults with one entry per degree of freedom (per input): their length is the system's
PER_AXIS_KEYS = ("controller.Am_diag", "controller.R_diag", "controller.Gamma1_diag", "controller.Gamma2_diag",
                  "controller.dead_zone", "faults.effectiveness", "actuators.gain")
MAX_LAG_PER_SUBSTEP = 0.5        # actuator bandwidth x RK4 substep (the lag's stage sampling)


def check_field(field: Field, value: Any) -> Any:
    """``value`` validated against ``field`` (any system's key; ``ScenarioError`` naming it)."""
    k = field.key
    if field.kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"{k}: expected true/false, got {value!r}")
        return value
    if field.kind == "str":
        if not isinstance(value, str):
            raise ScenarioError(f"{k}: expected a string, got {value!r}")
        if field.choices and value not in field.choices:
            raise ScenarioError(f"{k}: must be one of {list(field.choices)}, got {value!r}")
        return value
    if field.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{k}: expected an integer, got {value!r}")
        vals = [value]
    elif field.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{k}: expected a number, got {value!r}")
        value = float(value)
        vals = [value]
    else:
        if not isinstance(value, (list, tuple)) or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise ScenarioError(f"{k}: expected a list of numbers, got {value!r}")
        value = [float(v) for v in value]
        if field.length is not None and len(value) != field.length:
            raise ScenarioError(f"{k}: expected {field.length} numbers, got {len(value)}: {value}")
        vals = value
    for v in vals:
        if not math.isfinite(v):
            raise ScenarioError(f"{k}: must be finite, got {value!r}")
        if (field.low is not None and v < field.low) or (field.high is not None and v > field.high):
            raise ScenarioError(f"{k}: {value!r} is outside [{field.low}, {field.high}]")
    return value


def fields_of(sc: "Scenario") -> Dict[str, Field]:
    """Every key ``sc`` takes: ``SCHEMA``'s and those of the system it flies (its ``System.fields``)."""
    return dict(FIELDS, **{f.key: f for f in own_fields(sc.values)})


def own_fields(values: Dict[str, Any]) -> Tuple[Field, ...]:
    """The own keys of the system ``values`` names with ``system.name`` / ``system.module`` (its ``System.fields``)."""
    return tuple(_named_system(values).fields)


def refusal(key: str, values: Dict[str, Any], value: Any = None, where: str = "") -> str:
    """Why ``key`` (set to ``value``) is no key of the scenario ``values``: a key of the class or of another
    shipped system that this one does not read, or no key of any system. The message starts with
    ``where`` (default: the key)."""
    name = values.get("system.name", FIELDS["system.name"].default)
    where = where or key
    if key in FIELDS or _other_systems_fields().get(key):
        shown = "" if value is None else f", so {value!r} would change nothing; leave it out"
        return (f"{where}: system {name} does not read this key{shown} (the keys it reads: "
                f"smrac_ros.scenario.keys_read)")
    return f"{where}: unknown scenario key (known: see smrac_ros.scenario.SCHEMA and the system's own fields)"


def all_fields() -> Tuple[Tuple[str, Tuple[Field, ...]], ...]:
    """The class's keys and each shipped system's own, as ``(("class", SCHEMA), (name, fields), ...)``."""
    from smrac_ros import systems
    return (("class", SCHEMA),) + tuple((name, systems.shipped(name).fields) for name in systems.SHIPPED)


def check_value(key: str, value: Any, dof: int) -> Any:
    """One key's value validated as in a scenario file (``ScenarioError`` naming the key); ``dof``: the
    degrees of freedom of the system flown (the length of ``PER_AXIS_KEYS``: no default, a plug-in's is
    rarely 3)."""
    if key not in FIELDS:
        raise ScenarioError(f"{key}: unknown scenario key (known: see smrac_ros.scenario.SCHEMA)")
    value = check_field(FIELDS[key], value)
    if key in PER_AXIS_KEYS and len(value) != dof:
        raise ScenarioError(f"{key}: expected {dof} numbers (one per degree of freedom), got {len(value)}: {value}")
    return value


def flatten(tree: dict, prefix: str = "") -> Dict[str, Any]:
    """Nested dict -> {"a.b": value}."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def ros_parameters_section(doc: Any, source: str) -> dict:
    """The ``ros__parameters`` mapping of a ROS params file (under ``/**`` or any node name)."""
    if not isinstance(doc, dict) or not doc:
        raise ScenarioError(f"{source}: expected a ROS parameters file ('/**: ros__parameters: ...')")
    merged = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or "ros__parameters" not in body:
            raise ScenarioError(f"{source}: top-level key {node!r} has no 'ros__parameters' section")
        section = body["ros__parameters"]
        if not isinstance(section, dict):
            raise ScenarioError(f"{source}: {node}.ros__parameters must be a mapping")
        merged.update(section)
    return merged


class Scenario:
    """Validated scenario values, flat keys as in ``SCHEMA``."""

    def __init__(self, values: Dict[str, Any]) -> None:
        self.values = values

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    @classmethod
    def from_flat(cls, flat: Dict[str, Any], overrides: Optional[Dict[str, Any]] = None) -> "Scenario":
        """Validate a flat mapping (unknown keys are errors; missing keys take defaults)."""
        merged = dict(flat)
        merged.update(overrides or {})
        system = _named_system(merged)
        own, dof = {f.key: f for f in system.fields}, system.n
        for key in list(merged):
            if key not in FIELDS and key not in own:
                if another_systems_default(key, merged[key]):
                    del merged[key]          # a key of another system written back at its default (a recording's)
                    continue
                raise ScenarioError(refusal(key, merged, merged[key]))
        defaults = system.backend_defaults.get(merged.get("plant.backend", FIELDS["plant.backend"].default), {})
        values = {}
        for f in SCHEMA + tuple(own.values()):
            values[f.key] = check_field(f, merged[f.key]) if f.key in merged else defaults.get(f.key, f.default)
        for key in PER_AXIS_KEYS:        # one number per degree of freedom of the system flown
            if key not in merged and key not in defaults:
                values[key] = [FIELDS[key].default[0]] * dof
            if len(values[key]) != dof:
                raise ScenarioError(f"{key}: expected {dof} numbers (one per degree of freedom of system "
                                    f"{values['system.name']}), got {len(values[key])}: {values[key]}")
        _check_consistency(values, system)
        unread = unread_keys(values, merged, dof)
        if unread:
            raise ScenarioError(refusal(unread[0], values, merged[unread[0]]))
        return cls(values)

    @classmethod
    def from_yaml(cls, path, overrides: Optional[Dict[str, Any]] = None) -> "Scenario":
        """Read and validate a scenario file; ``overrides`` are flat keys (:meth:`from_files` of the one file)."""
        return cls.from_files([path], overrides)

    @classmethod
    def from_files(cls, paths, overrides: Optional[Dict[str, Any]] = None) -> "Scenario":
        """Read and validate a scenario from several parameter files, later ones winning key by key.

        As ROS layers several ``--params-file`` arguments: a base scenario, then fragments such as a
        sensor preset (``config/sensors_flight_grade.yaml``). ``overrides`` (flat keys) win over all.
        """
        flat: Dict[str, Any] = {}
        for path in paths:
            path = Path(path)
            try:
                text = path.read_text()
            except OSError as exc:
                raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
            flat.update(_flat_params(text, str(path)))
        return cls.from_flat(flat, overrides)

    @classmethod
    def from_yaml_text(cls, text: str, source: str = "<text>",
                       overrides: Optional[Dict[str, Any]] = None) -> "Scenario":
        """Validate a ROS params document given as text (e.g. stored in a recording)."""
        return cls.from_flat(_flat_params(text, source), overrides)

    def to_ros_yaml(self, use_sim_time: Optional[bool] = None, only_read: bool = False) -> str:
        """The scenario as a ROS parameters file (all keys, nested; ``use_sim_time`` too if given).

        ``only_read``: just the keys its system reads (``keys_read``), for a file a user reads and edits;
        the nodes and recordings get every key (each node declares them all).
        """
        tree: dict = {} if use_sim_time is None else {"use_sim_time": bool(use_sim_time)}
        reads = keys_read(self.values) if only_read else None
        for key, value in self.values.items():
            if reads is not None and key in FIELDS and key not in reads:
                continue
            node = tree
            parts = key.split(".")
            for part in parts[:-1]:
                node = node.setdefault(part, {})
            node[parts[-1]] = value
        return yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False)

    @property
    def dt_ns(self) -> int:
        """Control period in integer nanoseconds (sim time is k * dt_ns, never a float sum)."""
        return int(round(1e9 / self.values["scenario.control_rate_hz"]))

    @property
    def steps(self) -> int:
        """Number of control periods in the run."""
        return int(round(self.values["scenario.duration"] * 1e9 / self.dt_ns))


def _flat_params(text: str, source: str) -> Dict[str, Any]:
    """The flat scenario keys of a ROS parameters document."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{source}: not valid YAML ({exc.__class__.__name__})") from None
    flat = flatten(ros_parameters_section(doc, source))
    flat.pop("use_sim_time", None)          # a ROS parameter of every node, not a scenario key
    return flat


def _check_consistency(v: Dict[str, Any], system) -> None:
    """The keys together: the law and the plant are the system's, the lag is resolved, and the system's own
    ``check_scenario``."""
    from smrac_ros.systems.class_laws import law_choices        # its own laws and the class's
    laws = law_choices(system)
    if v["controller.law"] not in laws:
        raise ScenarioError(f"controller.law: {v['controller.law']!r} is no law of system {system.name}; it flies "
                            f"{', '.join(laws)}")
    if v["plant.backend"] not in system.backends:
        raise ScenarioError(f"plant.backend: {v['plant.backend']!r} is no plant of system {system.name}; it flies "
                            f"{', '.join(system.backends)}")
    # the plant's RK4 samples the lagged inputs at its stage times: they must resolve the lag
    h = 1.0 / (v["scenario.control_rate_hz"] * v["scenario.plant_substeps"])
    if v["actuators.bandwidth_rad_s"] * h > MAX_LAG_PER_SUBSTEP:
        need = math.ceil(v["actuators.bandwidth_rad_s"] / (v["scenario.control_rate_hz"] * MAX_LAG_PER_SUBSTEP))
        raise ScenarioError(f"actuators.bandwidth_rad_s: {v['actuators.bandwidth_rad_s']} rad/s is faster than "
                            f"{v['scenario.plant_substeps']} RK4 substeps at {v['scenario.control_rate_hz']} Hz resolve "
                            f"(bandwidth x substep <= {MAX_LAG_PER_SUBSTEP}); set scenario.plant_substeps >= {need}")
    stuck = v["faults.stuck"]
    if stuck != "none" and stuck not in system.input_labels:
        raise ScenarioError(f"faults.stuck: {stuck!r} is no input of system {system.name} "
                            f"(none, {', '.join(system.input_labels)})")
    if system.check_scenario is not None:
        system.check_scenario(v)


_SYSTEMS: Dict[str, Any] = {}          # per system.module / system.name, once a process
_READS: Dict[str, frozenset] = {}      # keys_read of each of them


def _system(values: Dict[str, Any]):
    """The System ``values`` flies (loaded once a process), or None for an unknown ``system.name``."""
    spec, name = values.get("system.module", ""), values.get("system.name", FIELDS["system.name"].default)
    ident = spec or name
    if ident not in _SYSTEMS:
        from smrac_ros import systems                # a plug-in may import this module
        if spec:
            system = systems.load_module_system(spec)
        elif name in systems.SHIPPED:
            system = systems.shipped(name)
        else:
            return None                              # _named_system names it
        taken = [f.key for f in system.fields if f.key in FIELDS]      # checked once, when it is loaded
        if taken:
            raise ScenarioError(f"system.name: system {system.name}'s own key {taken[0]!r} is one of the class's "
                                "(smrac_ros.scenario.SCHEMA)")
        _SYSTEMS[ident] = system
    return _SYSTEMS[ident]


def keys_read(values: Dict[str, Any]) -> frozenset:
    """Every scenario key the system ``values`` flies reads: the stack's (``STACK_KEYS``), its
    ``System.reads``, its own ``fields`` and, on the class's hardware, ``systems.hardware.HARDWARE_KEYS`` and
    the class's laws' ``systems.class_laws.LAW_KEYS``."""
    system = _system(values)
    if system is None:
        return frozenset(FIELDS)
    ident = values.get("system.module", "") or system.name
    if ident not in _READS:                   # every scenario's check asks: once a system, not once a member
        from smrac_ros.systems.class_laws import LAW_KEYS
        from smrac_ros.systems.hardware import HARDWARE_KEYS
        hardware = HARDWARE_KEYS + LAW_KEYS if system.hardware == "class" else ()
        _READS[ident] = (frozenset(STACK_KEYS) | frozenset(system.reads) | {f.key for f in system.fields}
                         | frozenset(hardware))
    return _READS[ident]


def _is_default(field: Field, value: Any, dof: int) -> bool:
    if field.key in PER_AXIS_KEYS:                  # the default for dof degrees of freedom
        return list(value) == [field.default[0]] * dof
    return value == field.default


def unread_keys(values: Dict[str, Any], given: Iterable[str], dof: int = 3) -> list:
    """The keys of ``given`` that the system ``values`` flies does not read but that are set to
    something other than their default (a default written back, as in a recording's scenario, is no
    choice of the user's and passes)."""
    reads = keys_read(values)
    return [k for k in given if k in FIELDS and k not in reads and not _is_default(FIELDS[k], values[k], dof)]


def _named_system(merged: Dict[str, Any]):
    """The System ``merged`` names with ``system.name`` and ``system.module`` (``ScenarioError`` naming the
    key when they name none, or two different ones)."""
    from smrac_ros import systems                          # a plug-in may import this module
    spec = check_field(FIELDS["system.module"], merged.get("system.module", ""))
    name = check_field(FIELDS["system.name"], merged.get("system.name", FIELDS["system.name"].default))
    if not spec and name not in systems.SHIPPED:
        raise ScenarioError(f"system.name: {name!r} is none of {', '.join(systems.SHIPPED)} (a system of your own: "
                            "system.module)")
    system = _system(merged)
    if spec and name != system.name:
        raise ScenarioError(f"system.name: {name!r}, but system.module {spec} is the system {system.name!r}")
    return system


def _other_systems_fields() -> Dict[str, Field]:
    """The own keys of every shipped system (for the refusal of a key the system flown does not have)."""
    return {f.key: f for _, fields in all_fields()[1:] for f in fields}


def another_systems_default(key: str, value: Any) -> bool:
    """``key`` is another shipped system's own, set to its default."""
    f = _other_systems_fields().get(key)
    try:
        return f is not None and check_field(f, value) == f.default
    except ScenarioError:
        return False


def parse_overrides(items: Iterable[str]) -> Dict[str, Any]:
    """``["controller.nu:=0.1", ...]`` (ROS ``-p`` syntax, YAML values) -> flat dict."""
    out = {}
    for item in items:
        if ":=" not in item:
            raise ScenarioError(f"{item}: an override is key:=value")
        key, text = item.split(":=", 1)
        key = key.split(".", 1)[1] if key.split(".", 1)[0].endswith("_node") else key
        out[key.strip()] = yaml.safe_load(text)
    return out


def shipped_config(name: str) -> str:
    """Path of a config shipped with the package, e.g. ``paper_disturbed.yaml``.

    Looks in the source tree (``<repo>/config``) and in a colcon/ament install
    (``<prefix>/share/smrac_ros/config``), so the tools' defaults work from any directory.
    """
    here = Path(__file__).resolve().parent
    candidates = [here.parent / "config" / name]
    candidates += [p / "share" / "smrac_ros" / "config" / name for p in here.parents]
    for c in candidates:
        if c.is_file():
            return str(c)
    return str(Path("config") / name)
