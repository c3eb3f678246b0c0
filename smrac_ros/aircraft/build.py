"""Turn a validated Scenario into the pure objects of a run (shared by simulators and nodes)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.controller import AircraftController
from smrac_ros.systems.estimates import EstimatesFileError, load_estimates
from smrac_ros.aircraft.maneuver import HeldInputReference, Maneuver, ManeuverSpec
from smrac_ros.aircraft.plant import AircraftPlant, FaultSpec
from smrac_ros.aircraft.sensors import sensors_of
from smrac_ros.systems.sensors import ClassSensors
from smrac_ros.aircraft.keys import DERIVATIVES_PERTURBED_DEFAULT, SAMPLED_DATA_LAWS
from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.systems.actuators import ActuatedInput
from smrac_ros.systems.class_laws import class_law
from smrac_ros.systems.gains import gains, scenario_key
from smrac_ros.systems.hardware import delay_steps


def identified_f16(sc: Scenario):
    """The jsbsim backend's nominal model (JSBSim's F-16 identified at the scenario's flight condition)
    and the autothrottle's feed-forward (throttle per n^2 - 1, from the trim of the scenario's turn).

    Refuses (``ScenarioError``) an aircraft the backend cannot fly, a condition that cannot be
    trimmed level, or a turn of ``maneuver.load_factor`` there that the engine cannot sustain,
    naming what is missing. A ``JSBSimSetupError`` (JSBSim missing, a cache that cannot be
    written) is the environment's, not the scenario's, and is raised as it is.
    """
    from smrac_ros.aircraft import identify as ident
    from smrac_ros.aircraft import jsbsim_f16 as J
    h, V = sc["flight.altitude_ft"], sc["flight.airspeed_fps"]
    J.check_aircraft(sc["plant.aircraft"])
    try:
        result = ident.identified(h, V)
        turn = ident.sustained_turn(h, V, sc["maneuver.load_factor"])
    except ident.TrimError as exc:     # bad input; a JSBSimSetupError (the machine's) passes through
        raise ScenarioError(str(exc)) from None
    return result, (turn - result.trim.throttle) / (sc["maneuver.load_factor"] ** 2 - 1.0)


def nominal_params(sc: Scenario) -> ac.AircraftParams:
    """The nominal airplane with the scenario's actuator limits.

    structured backend: the parameter set (the controller's knowledge; the plant is it perturbed).
    jsbsim backend: the F-16's identified model (the controller knows it perturbed; the plant is
    JSBSim). With ``controller.pitch_terms``, the regressor's extra pitch columns and their
    nominal coefficients (the F-16's hinge slopes identified from JSBSim; otherwise 0).
    """
    jsbsim = sc["plant.backend"] == "jsbsim"
    ident_f16 = identified_f16(sc)[0] if jsbsim else None
    P = ident_f16.params if jsbsim else ac.parameter_set(sc["aircraft.parameter_set"])
    P = P.with_derivatives(P.derivatives)
    terms = ac.make_pitch_terms(sc["controller.pitch_terms"], sc["controller.pitch_hinges_deg"])
    if terms:
        # the F-16's hinge slopes are identified from JSBSim; the structured plant has none (0), nor a bias
        values = {}
        hinges = tuple(t.breakpoint for t in terms if t.breakpoint is not None)
        if jsbsim and hinges:
            from smrac_ros.aircraft import identify as ident
            values = ident.hinge_slopes(sc["flight.altitude_ft"], sc["flight.airspeed_fps"], hinges)[0]
        P = P.with_pitch_terms(terms, values)
    if sc["actuators.min_deg"]:
        P.surface_min = np.radians(sc["actuators.min_deg"])
    if sc["actuators.max_deg"]:
        P.surface_max = np.radians(sc["actuators.max_deg"])
    if sc["actuators.rate_dps"]:
        rate = np.radians(sc["actuators.rate_dps"])
        P.surface_rate = np.where(rate == 0.0, np.inf, rate)
    if jsbsim:
        # the identified model is in deviation from the level trim, its surfaces too (JSBSimPlant adds the
        # trim's back); the scenario's limits are the airplane's absolute positions
        trim_surfaces = ident_f16.trim.surfaces
        P.surface_min, P.surface_max = P.surface_min - trim_surfaces, P.surface_max - trim_surfaces
    if np.any(P.surface_min >= P.surface_max):
        raise ScenarioError(f"actuators.min_deg: must be below actuators.max_deg, got "
                            f"{np.degrees(P.surface_min).tolist()} / {np.degrees(P.surface_max).tolist()}")
    return P


def _perturbed_names(sc: Scenario, nominal: ac.AircraftParams) -> list:
    names = list(DERIVATIVES_PERTURBED_DEFAULT) + (list(ac.WELL_KNOWN) if sc["perturbation.include_well_known"] else [])
    return names + [t.name for t in nominal.pitch_terms]     # drawn after the paper's: their draws stay as they were


def _drawn(params: ac.AircraftParams, names, fraction: float, seed: int, mode: str) -> ac.AircraftParams:
    """``params`` with each named derivative times (1 + fraction * xi), xi drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    xi = rng.uniform(-1.0, 1.0, len(names)) if mode == "uniform" else rng.choice([-1.0, 1.0], len(names))
    d = dict(params.derivatives)
    for name, factor in zip(names, xi):
        d[name] = d[name] * (1.0 + fraction * factor)
    return params.with_derivatives(d)


def perturbed_params(sc: Scenario, nominal: ac.AircraftParams) -> ac.AircraftParams:
    """The true plant: each perturbed derivative times (1 + fraction * xi), xi seeded."""
    return _drawn(nominal, _perturbed_names(sc, nominal), sc["perturbation.fraction"], sc["perturbation.seed"],
                  sc["perturbation.mode"])


def faults(sc: Scenario, truth: ac.AircraftParams):
    """The in-flight faults of a scenario (``FaultSpec``), or None when ``faults.*`` change nothing.

    The damage draw (``faults.derivatives_fraction``) multiplies the true airplane's perturbed
    derivatives by (1 + fraction * xi), xi uniform from ``faults.derivatives_seed``: the structured
    plant flies the damaged derivatives; on JSBSim (the true airplane being its identified model
    there) the difference enters as body moments, held over each control period.
    """
    eff = tuple(float(e) for e in sc["faults.effectiveness"])
    stuck = None if sc["faults.stuck"] == "none" else ac.SURFACE_LABELS.index(sc["faults.stuck"])
    fraction = sc["faults.derivatives_fraction"]
    if all(e == 1.0 for e in eff) and stuck is None and fraction == 0.0:
        return None
    extra = {}
    if fraction > 0.0:
        damaged = _drawn(truth, _perturbed_names(sc, truth), fraction, sc["faults.derivatives_seed"], "uniform")
        extra = {"damaged": damaged, "delta_A": ac.a_matrix(damaged) - ac.a_matrix(truth),
                 "delta_B": ac.b_matrix(damaged) - ac.b_matrix(truth), "regressor": ac.make_regressor(truth)}
    step = int(math.ceil(sc["faults.time_s"] * 1e9 / sc.dt_ns - 1e-9))
    return FaultSpec(step=step, effectiveness=eff, stuck=stuck, **extra)


def known_and_true(sc: Scenario):
    """(what the controller knows, the true airplane) of a scenario.

    structured backend: the parameter set, and the plant's perturbed copy of it. jsbsim backend:
    the plant is JSBSim, so the paper's error is in what the controller knows (its initial
    estimates and the model the reference is designed on): the identified model perturbed, and
    the identified model itself standing for the truth (records' A_true, B_true).
    """
    nominal = nominal_params(sc)
    perturbed = perturbed_params(sc, nominal)
    return (perturbed, nominal) if sc["plant.backend"] == "jsbsim" else (nominal, perturbed)


def design(sc: Scenario, nominal: ac.AircraftParams) -> Maneuver:
    """The continuous reference maneuver of the scenario, from the nominal model."""
    spec = ManeuverSpec(load_factor=sc["maneuver.load_factor"],
                        heading_change=math.radians(sc["maneuver.heading_change_deg"]),
                        roll_in_start=sc["maneuver.roll_in_start"], roll_duration=sc["maneuver.roll_duration"],
                        duration=sc["maneuver.duration"])
    try:
        return Maneuver(nominal.paper_structure(), spec)   # the extra pitch terms are the controller's alone
    except ValueError as exc:
        raise ScenarioError(f"maneuver: {exc}") from None


def maneuver(sc: Scenario, nominal: ac.AircraftParams) -> HeldInputReference:
    """The sampled-data reference: the design flown by the nominal airplane with ZOH at the control rate."""
    return HeldInputReference(design(sc, nominal), sc.dt_ns, sc["scenario.plant_substeps"])


def controller(sc: Scenario, nominal: ac.AircraftParams, cache=None):
    """The law of ``controller.law`` on the known model (an ``AircraftController`` for SMRAC and dynamic
    inversion, starting from the nominal model or ``controller.initial_estimates_file``; an
    INDI, L1 and the incremental SMRAC otherwise: the class's, ``smrac_ros.systems.class_laws``)."""
    law = sc["controller.law"]
    if law in SAMPLED_DATA_LAWS:           # the class's, on this airplane's SMRAC law and its alpha/beta loop
        outer = AircraftController(nominal, gains(sc, cache), sc["controller.alpha_beta_loop"], sc["controller.k_alpha"],
                                   sc["controller.k_beta"])
        input_model = None
        if sc["controller.indi_surfaces"] == "model" and law != "l1":
            input_model = ActuatedInput(nominal.surface_rate, nominal.surface_min, nominal.surface_max,
                                        sc["scenario.plant_substeps"], sc["actuators.bandwidth_rad_s"],
                                        delay_steps(sc))
        ctrl = class_law(sc, outer.smrac, (ac.STATE_LABELS[3:6], ac.SURFACE_LABELS),
                         reference_rates=outer.reference_rates, input_model=input_model)
        ctrl.u_r_columns = True          # the reference's vector carries the trim after omega_r_dot (a batch's u_r)
        return ctrl
    initial = None
    if sc["controller.initial_estimates_file"]:
        try:
            initial = load_estimates(sc["controller.initial_estimates_file"], len(ac.regressor_labels(nominal)))
        except EstimatesFileError as exc:
            raise ScenarioError(f"controller.initial_estimates_file: {exc}") from None
    return AircraftController(nominal, gains(sc, cache), sc["controller.alpha_beta_loop"],
                              sc["controller.k_alpha"], sc["controller.k_beta"], sample_time=sc.dt_ns * 1e-9,
                              initial_estimates=initial, pitch_terms_max=math.radians(sc["controller.pitch_terms_max_dps2"]))


def initial_state(sc: Scenario, man: Maneuver) -> np.ndarray:
    """Reference state at t=0 plus the configured initial-condition errors."""
    err = np.radians(np.concatenate([sc["initial_errors.attitude_deg"], sc["initial_errors.body_rates_dps"],
                                     sc["initial_errors.air_data_deg"]]))
    return man.initial_state() + err


def disturbance(sc: Scenario) -> np.ndarray:
    return np.radians(sc["disturbance.accel_dps2"])


REFERENCE_KEYS = ("plant.backend", "flight.altitude_ft", "flight.airspeed_fps", "aircraft.parameter_set", "actuators.min_deg", "actuators.max_deg", "actuators.rate_dps",
                  "maneuver.load_factor", "maneuver.heading_change_deg", "maneuver.roll_in_start",
                  "maneuver.roll_duration", "maneuver.duration", "scenario.control_rate_hz", "scenario.plant_substeps")


# the jsbsim backend designs the reference on the perturbed identified model
PERTURBATION_KEYS = ("perturbation.seed", "perturbation.fraction", "perturbation.mode", "perturbation.include_well_known")


def reference_key(sc: Scenario) -> tuple:
    """What the reference of a scenario depends on (the nominal model, the maneuver, the period)."""
    return scenario_key(sc, REFERENCE_KEYS + (PERTURBATION_KEYS if sc["plant.backend"] == "jsbsim" else ()))


@dataclass
class AircraftObjects:
    """Everything a run needs, built once from a scenario."""

    scenario: Scenario
    nominal: ac.AircraftParams
    truth: ac.AircraftParams
    maneuver: HeldInputReference    # the sampled-data reference; maneuver.design is the continuous one
    plant: AircraftPlant
    controller: AircraftController
    sensors: ClassSensors           # what the controller is given of the plant's state (``measure``)


def build(sc: Scenario, cache=None) -> AircraftObjects:
    """All pure objects of a run.

    ``cache``: an optional dict that keeps, across calls, the reference of each distinct
    (nominal model, maneuver, period) and the gains of each distinct controller setting (the
    batched simulator builds many members on one reference; the design solve is most of a
    build's cost, the gains' Lyapunov solve most of the rest).
    """
    if sc["system.name"] != "aircraft" or sc["system.module"]:
        raise ScenarioError(f"system.name: {sc['system.module'] or sc['system.name']!r}; smrac_ros.aircraft flies 'aircraft'")
    nominal, truth = known_and_true(sc)
    if cache is None:
        man = maneuver(sc, nominal)
    else:
        key = ("maneuver",) + reference_key(sc)
        if key not in cache:
            cache[key] = maneuver(sc, nominal)
        man = cache[key]
    if sc["plant.backend"] == "jsbsim":
        from smrac_ros.aircraft.jsbsim_plant import JSBSimPlant
        ident, throttle_per_n2 = identified_f16(sc)
        plant = JSBSimPlant(ident.trim, initial_state(sc, man), disturbance(sc), sc.dt_ns * 1e-9,
                            sc["scenario.plant_substeps"], sc["actuators.bandwidth_rad_s"], delay_steps(sc),
                            truth.surface_rate, truth.surface_min, truth.surface_max, throttle_per_n2)
    else:
        plant = AircraftPlant(truth, initial_state(sc, man), disturbance(sc), sc["scenario.plant_substeps"],
                              sc["actuators.bandwidth_rad_s"], delay_steps(sc))
    plant.fault = faults(sc, truth)
    gain = [float(g) for g in sc["actuators.gain"]]
    plant.gain = gain if any(g != 1.0 for g in gain) else None
    return AircraftObjects(sc, nominal, truth, man, plant, controller(sc, nominal, cache), sensors_of(sc))
