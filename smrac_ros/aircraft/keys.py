"""The airplane's own scenario keys (its ``System.fields``), its laws and backends, and the checks of its keys.

These keys exist only where ``system.name`` is ``aircraft``; the class's keys (``smrac_ros.scenario.SCHEMA``)
are every system's. The degree-named actuator, sensor and damage keys are the airplane's names for the
class's ``actuators.min`` ... ``faults.parameters_fraction``, which it refuses (``CLASS_HARDWARE_ONLY``).
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

from smrac_ros.scenario import SCHEMA, Field, ScenarioError

LAWS = ("smrac", "indi", "l1", "dynamic_inversion", "incremental_smrac", "adaptive_indi", "rls_indi")     # controller.law: SMRAC (its own controller) and the class's laws
SAMPLED_DATA_LAWS = ("indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi")     # filters at the control rate (no continuous-time form)
BACKENDS = ("structured", "jsbsim")       # our 8-state model, JSBSim's F-16 (smrac_ros.aircraft.jsbsim_plant)
UNCERTAINTY = "perturbation.fraction=0.1,0.2,0.3,0.4,0.5,0.6"     # campaign --compare's default sweep
DERIVATIVES_PERTURBED_DEFAULT = ("lb", "lq", "lr", "lba", "lra", "lp", "lda", "ldr", "mba", "mbq",
                                 "mad", "mde", "nb", "nr", "np", "npa", "nq", "nda", "ndr")

FIELDS: Tuple[Field, ...] = (
    Field("plant.aircraft", "str", "f16", "jsbsim backend: the JSBSim aircraft flown (f16, the one with a "
          "direct-surface model and an identified structured model here)"),
    Field("flight.altitude_ft", "float", 5000.0, "jsbsim backend: altitude of the level trim and the turn [ft]", 0.0, 50000.0),
    Field("flight.airspeed_fps", "float", 900.0, "jsbsim backend: airspeed, held by the autothrottle [ft/s]", 300.0, 2000.0),
    Field("aircraft.parameter_set", "str", "A", "Derivative set of shared/aircraft/README.md", choices=("A", "B")),
    Field("perturbation.fraction", "float", 0.3, "Plant derivative error: nominal*(1 + fraction*U(-1,1))", 0.0, 0.95),
    Field("perturbation.seed", "int", 1, "Seed of the perturbation draw", 0, 2**31 - 1),
    Field("perturbation.mode", "str", "uniform", "uniform: U(-1,1) factors; signs: exactly +-fraction", choices=("uniform", "signs")),
    Field("perturbation.include_well_known", "bool", False, "Also perturb z_alpha and y_beta (harder variant)"),
    Field("initial_errors.attitude_deg", "floats", [0.0, 0.0, 0.0], "phi, theta, psi plant minus reference at t=0 [deg]", -90.0, 90.0, 3),
    Field("initial_errors.body_rates_dps", "floats", [0.0, 0.0, 0.0], "p, q, r plant minus reference at t=0 [deg/s]", -180.0, 180.0, 3),
    Field("initial_errors.air_data_deg", "floats", [0.0, 0.0], "alpha, beta plant minus reference at t=0 [deg]", -30.0, 30.0, 2),
    Field("disturbance.accel_dps2", "floats", [0.0, 0.0, 0.0], "Constant d on p', q', r' [deg/s^2]", -1000.0, 1000.0, 3),
    Field("actuators.min_deg", "floats", [-25.0, -30.0, -24.0], "Surface lower limits aileron, rudder, elevator [deg] (Set A's)", -90.0, 90.0, 3),
    Field("actuators.max_deg", "floats", [25.0, 30.0, 24.0], "Surface upper limits [deg] (Set A's)", -90.0, 90.0, 3),
    Field("actuators.rate_dps", "floats", [0.0, 0.0, 0.0], "Surface rate limits [deg/s]; 0 = none (Set A's source gives none)", 0.0, 10000.0, 3),
    Field("sensors.noise_attitude_deg", "float", 0.0, "White noise on the measured phi, theta, psi, rms per "
          "sample [deg]", 0.0, 90.0),
    Field("sensors.noise_rates_dps", "float", 0.0, "White noise on the measured p, q, r, rms per sample [deg/s]",
          0.0, 1000.0),
    Field("sensors.noise_air_data_deg", "float", 0.0, "White noise on the measured alpha, beta, rms per sample [deg]",
          0.0, 90.0),
    Field("sensors.noise_surfaces_deg", "float", 0.0, "White noise on the measured surface positions, rms per "
          "sample [deg]", 0.0, 90.0),
    Field("sensors.bias_attitude_deg", "floats", [0.0, 0.0, 0.0], "Constant bias of the measured phi, theta, psi "
          "[deg]", -90.0, 90.0, 3),
    Field("sensors.bias_rates_dps", "floats", [0.0, 0.0, 0.0], "Constant bias of the measured p, q, r [deg/s]",
          -1000.0, 1000.0, 3),
    Field("sensors.bias_air_data_deg", "floats", [0.0, 0.0], "Constant bias of the measured alpha, beta [deg]",
          -90.0, 90.0, 2),
    Field("faults.derivatives_fraction", "float", 0.0, "Damage at faults.time_s: every perturbed derivative of the "
          "true airplane times (1 + fraction U(-1,1)), a second draw (on JSBSim: the identified model's change as body "
          "moments); 0 = none", 0.0, 0.95),
    Field("faults.derivatives_seed", "int", 2, "Seed of the damage draw", 0, 2**31 - 1),
    Field("controller.indi_surfaces", "str", "measured", "INDI: surface positions from the sensors (measured) "
          "or from the law's own model of the scenario's actuator (model: an airplane without surface sensors)",
          choices=("measured", "model")),
    Field("controller.pitch_terms", "str", "none", "Extra regressor columns of the pitch row (the class allows "
          "any g): bias = a constant 1 (an unmodelled pitching moment); hinges = max(0, alpha - alpha_k) at "
          "controller.pitch_hinges_deg; bias_hinges = both", choices=("none", "bias", "hinges", "bias_hinges")),
    Field("controller.pitch_hinges_deg", "floats", [0.0, 5.0, 10.0], "Breakpoints alpha_k of the hinge terms, absolute "
          "alpha [deg] (JSBSim F-16: its C_m(alpha) table's, identified there; structured plant: nominal 0)",
          -20.0, 45.0),
    Field("controller.pitch_terms_max_dps2", "float", 60.0, "The most an extra pitch term may add to q' (a hinge: "
          "10 deg past its breakpoint); with box_fraction, the least half-width of its coefficient's box [deg/s^2]",
          0.0, 1e4),
    Field("controller.alpha_beta_loop", "bool", False, "Modify q_r, r_r from alpha/beta errors (paper, Ref. 24)"),
    Field("controller.k_alpha", "float", 1.0, "alpha-loop gain: q_r -= k_alpha (alpha - alpha_r) [1/s]", 0.0, 100.0),
    Field("controller.k_beta", "float", 1.0, "beta-loop gain: r_r += k_beta (beta - beta_r) [1/s]", 0.0, 100.0),
    Field("maneuver.load_factor", "float", 9.0, "Load factor of the level turn [g]", 1.0001, 15.0),
    Field("maneuver.heading_change_deg", "float", 180.0, "Heading change [deg]", 1.0, 720.0),
    Field("maneuver.roll_in_start", "float", 1.0, "Start of the roll-in [s]", 0.0, 1e4),
    Field("maneuver.roll_duration", "float", 2.0, "Duration of the roll-in and the roll-out [s]", 0.1, 100.0),
    Field("maneuver.duration", "float", 20.0, "Length of the maneuver timeline [s]; the reference holds after it", 1.0, 36000.0),
)

# the class's keys of actuators, sensors, damage and INDI's input model that the airplane names its own way (above)
CLASS_HARDWARE_ONLY = ("actuators.min", "actuators.max", "actuators.rate", "sensors.noise_sigma", "sensors.noise_omega",
                       "sensors.noise_eta", "sensors.noise_input", "sensors.bias_sigma", "sensors.bias_omega",
                       "sensors.bias_eta", "faults.parameters_fraction", "faults.seed", "controller.indi_inputs")
# the class's keys the airplane reads: all but those (its own, FIELDS, it reads by being its own)
READS = tuple(f.key for f in SCHEMA if f.key not in CLASS_HARDWARE_ONLY)
# Defaults that depend on the plant backend: JSBSim's F-16 flies with its actuators (first order,
# 20.2 rad/s; rate limits aileron 80, rudder 120, elevator 60 deg/s) and its surface ranges
# (aileron +-0.375, rudder +-0.524, elevator +-0.436 rad), unless the scenario sets them.
F16_RANGE_DEG = [21.486, 30.023, 24.981]
BACKEND_DEFAULTS: Dict[str, Dict[str, Any]] = {
    "jsbsim": {"actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": [80.0, 120.0, 60.0],
               "actuators.min_deg": [-v for v in F16_RANGE_DEG], "actuators.max_deg": list(F16_RANGE_DEG)}}


def check(v: Dict[str, Any]) -> None:
    """The airplane's keys together: surface limits in order, the hinges of the pitch terms, the turn's timeline
    (``ScenarioError`` naming the key)."""
    if any(lo >= hi for lo, hi in zip(v["actuators.min_deg"], v["actuators.max_deg"])):
        raise ScenarioError(f"actuators.min_deg: must be below actuators.max_deg, got "
                            f"{v['actuators.min_deg']} / {v['actuators.max_deg']}")
    if v["controller.pitch_terms"] in ("hinges", "bias_hinges"):
        hinges = v["controller.pitch_hinges_deg"]
        if not hinges or len(set(hinges)) != len(hinges):
            raise ScenarioError(f"controller.pitch_hinges_deg: controller.pitch_terms {v['controller.pitch_terms']} "
                                f"needs one or more distinct breakpoints, got {hinges}")
    if v["maneuver.roll_in_start"] + 2 * v["maneuver.roll_duration"] >= v["maneuver.duration"]:
        raise ScenarioError(f"maneuver.roll_duration: roll-in and roll-out ({v['maneuver.roll_duration']} s each, "
                            f"from {v['maneuver.roll_in_start']} s) do not fit in maneuver.duration "
                            f"{v['maneuver.duration']} s")
