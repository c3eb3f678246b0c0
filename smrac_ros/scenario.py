"""The scenario: one YAML file, read by the in-process simulators and, as ROS parameters, by every node.

File format (a standard ROS 2 parameters file, so ``--ros-args --params-file`` reads it)::

    /**:
      ros__parameters:
        aircraft: {parameter_set: A}
        perturbation: {fraction: 0.3, seed: 1}
        ...

Nested keys are flattened with dots ("perturbation.fraction"), as ROS does. ``SCHEMA`` lists
every key with its type, default, range and description; the nodes declare their parameters
from it. Nothing runs on a half-valid file: every problem raises ``ScenarioError`` naming the key.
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


LAW_CHOICES = ("smrac", "indi", "l1", "dynamic_inversion", "incremental_smrac")     # controller.law (smrac_ros.aircraft.laws)
SPACECRAFT_LAWS = ("smrac", "dynamic_inversion", "mrp_feedback", "mrp_steering")   # system spacecraft's (Basilisk's own two)
SYSTEMS = ("aircraft", "spacecraft")      # system.name: the members of the class this package ships
SAMPLED_DATA_LAWS = ("indi", "l1", "incremental_smrac")     # the laws of aircraft.laws: filters at the control rate
DERIVATIVES_PERTURBED_DEFAULT = ("lb", "lq", "lr", "lba", "lra", "lp", "lda", "ldr", "mba", "mbq",
                                 "mad", "mde", "nb", "nr", "np", "npa", "nq", "nda", "ndr")

# system spacecraft (smrac_ros.spacecraft): the keys of its model, reference and Basilisk's baselines.
# perturbation.*, initial_errors.attitude_deg (a rotation vector here) / body_rates_dps and controller.* are shared.
SPACECRAFT_SCHEMA: Tuple[Field, ...] = (
    Field("spacecraft.inertia", "floats", [900.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 600.0], "The nominal "
          "inertia about the center of mass, row by row (what the controller knows; the true one is drawn "
          "from it with perturbation.fraction) [kg m^2]", -1e9, 1e9, 9),
    Field("spacecraft.torque_max_nm", "floats", [1.0, 1.0, 1.0], "Body-torque limit of the torquer, per axis [N m]",
          1e-9, 1e6, 3),
    Field("spacecraft.disturbance_nm", "floats", [0.0, 0.0, 0.0], "Constant disturbance torque d in body axes [N m]",
          -1e6, 1e6, 3),
    Field("spacecraft.sigma_start", "floats", [0.1, 0.2, -0.3], "Reference attitude before the slew (MRP of "
          "[RN], |sigma| <= 1)", -1.0, 1.0, 3),
    Field("spacecraft.sigma_target", "floats", [-0.3, 0.4, 0.2], "Reference attitude after the slew (MRP)",
          -1.0, 1.0, 3),
    Field("spacecraft.slew_start_s", "float", 10.0, "Start of the eigenaxis slew [s]", 0.0, 1e6),
    Field("spacecraft.slew_duration_s", "float", 120.0, "Duration of the rest-to-rest slew [s]", 1e-3, 1e6),
    Field("spacecraft.track_start_s", "float", 200.0, "The reference frame starts turning (after the slew) [s]",
          0.0, 1e6),
    Field("spacecraft.track_ramp_s", "float", 30.0, "Its rate ramps up over this [s]", 1e-3, 1e6),
    Field("spacecraft.track_rate_dps", "floats", [0.2, -0.1, 0.3], "Angular velocity of the tracked frame, "
          "components in R [deg/s]", -100.0, 100.0, 3),
    Field("spacecraft.wheels", "bool", False, "Three balanced reaction wheels (spin axes the body axes) instead of "
          "the torquer; the hub inertia includes them"),
    Field("spacecraft.wheel_js", "float", 0.1, "Spin-axis inertia of each wheel [kg m^2]", 1e-6, 1e3),
    Field("spacecraft.wheel_torque_max_nm", "float", 0.2, "Wheel motor torque limit [N m]", 1e-9, 1e3),
    Field("spacecraft.wheel_speed_max_rpm", "float", 6000.0, "Wheel speed limit [rpm]", 1.0, 1e6),
    Field("spacecraft.wheel_speeds_rpm", "floats", [0.0, 0.0, 0.0], "Wheel speeds at t = 0 [rpm]", -1e6, 1e6, 3),
    Field("controller.saturation_freeze", "bool", False, "system spacecraft, SMRAC: hold the estimates over a "
          "period whose command the torque limit clipped (the adaptation does not wind up on an error the actuator "
          "could not remove)"),
    Field("controller.mrp_K", "float", 3.5, "mrp_feedback: K [N m] (Basilisk's example)", 0.0, 1e9),
    Field("controller.mrp_P", "float", 30.0, "mrp_feedback: P [N m s]", 0.0, 1e9),
    Field("controller.mrp_Ki", "float", 0.0002, "mrp_feedback: integral gain Ki (<= 0: no integral term)", -1.0, 1e9),
    Field("controller.mrp_integral_limit", "float", 0.0, "mrp_feedback: bound of the integral feedback "
          "(0: Basilisk's examples' 2 / Ki * 0.1)", 0.0, 1e12),
    Field("controller.mrp_K1", "float", 0.05, "mrp_steering: K1 [1/s]", 0.0, 1e6),
    Field("controller.mrp_K3", "float", 0.75, "mrp_steering: K3 [1/s]", 0.0, 1e6),
    Field("controller.mrp_omega_max_dps", "float", 1.0, "mrp_steering: omega_max [deg/s]", 1e-6, 1e4),
    Field("controller.servo_Ki", "float", 5.0, "rateServoFullNonlinear: Ki", -1.0, 1e9),
    Field("controller.servo_P", "float", 150.0, "rateServoFullNonlinear: P [N m s]", 0.0, 1e9),
    Field("controller.servo_integral_limit", "float", 0.0, "rateServoFullNonlinear: bound of its integral "
          "(0: Basilisk's examples' 2 / Ki * 0.1)", 0.0, 1e12),
)

SCHEMA: Tuple[Field, ...] = (
    Field("system.name", "str", "aircraft", "The member of the class flown: aircraft (the paper's F/A-18-like "
          "airplane, or JSBSim's F-16), spacecraft (a rigid craft on MRPs, optionally with reaction wheels), or the "
          "name of the plug-in system.module loads"),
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
    Field("plant.backend", "str", "structured", "structured: our 8-state model with perturbed derivatives; jsbsim: "
          "JSBSim's F-16 (its own aerodynamics) with surfaces commanded directly; basilisk (system spacecraft): "
          "Basilisk's Spacecraft hub with an external torque", choices=("structured", "jsbsim", "basilisk")),
    Field("plant.aircraft", "str", "f16", "jsbsim backend: the JSBSim aircraft flown (f16, the one with a "
          "direct-surface model and an identified structured model here)"),
    Field("flight.altitude_ft", "float", 5000.0, "jsbsim backend: altitude of the level trim and the turn [ft]", 0.0, 50000.0),
    Field("flight.airspeed_fps", "float", 900.0, "jsbsim backend: airspeed, held by the autothrottle [ft/s]", 300.0, 2000.0),
    Field("reference.mode", "str", "lockstep", "lockstep: a sample for each /clock tick of our plant; timer: on a "
          "timer at scenario.control_rate_hz on the node's ROS clock", choices=("lockstep", "timer")),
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
    Field("actuators.bandwidth_rad_s", "float", 0.0, "First-order lag of every surface, in front of the rate and "
          "position limits [rad/s]; 0 = instantaneous", 0.0, 1e4),
    Field("actuators.delay_steps", "int", 0, "Pure transport delay of the surface command, in front of the lag "
          "[control steps]", 0, 10000),
    Field("actuators.min", "floats", [], "Position limits of the inputs, one per channel or one for all, in "
          "the system's input units (every system but the aircraft: its actuators.min_deg); empty = none",
          -1e12, 1e12),
    Field("actuators.max", "floats", [], "Upper position limits, as actuators.min", -1e12, 1e12),
    Field("actuators.rate", "floats", [], "Rate limits of the inputs [input unit/s], as actuators.min; 0 = none",
          0.0, 1e12),
    Field("sensors.noise_sigma", "floats", [0.0], "White noise on the measured sigma, rms per sample, one for the "
          "group or one per channel, in the system's units (every system but the aircraft: its degree-named keys)",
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
    Field("sensors.latency_steps", "int", 0, "What the controller sees is this many control steps old (a "
          "sensor-side delay, which no law sees in its measured surfaces) [control steps]", 0, 10000),
    Field("sensors.seed", "int", 0, "Seed of the sensor noise (the same draws under every law)", 0, 2**31 - 1),
    Field("faults.time_s", "float", 6.0, "When the faults below happen (the paper's turn is under way at 6 s) [s]",
          0.0, 36000.0),
    Field("faults.effectiveness", "floats", [1.0, 1.0, 1.0], "Fraction of each input's effect left after "
          "faults.time_s, one per input channel (the aircraft's aileron, rudder, elevator): the plant gets the "
          "actuator's position times it (on JSBSim: the deflection the aerodynamics see), while the measured "
          "positions stay what the actuator did; 1 = no fault", 0.0, 1.0),
    Field("faults.stuck", "str", "none", "An input (its label: the aircraft's aileron, rudder or elevator) frozen "
          "where it is at faults.time_s"),
    Field("faults.derivatives_fraction", "float", 0.0, "Damage at faults.time_s: every perturbed derivative of the "
          "true airplane times (1 + fraction U(-1,1)), a second draw (on JSBSim: the identified model's change as body "
          "moments); 0 = none", 0.0, 0.95),
    Field("faults.derivatives_seed", "int", 2, "Seed of the damage draw", 0, 2**31 - 1),
    Field("faults.parameters_fraction", "float", 0.0, "Damage at faults.time_s (every system but the aircraft, "
          "whose name for it is faults.derivatives_fraction): every nonzero entry of the truth's A and B times "
          "(1 + fraction U(-1,1)), drawn from faults.seed; 0 = none", 0.0, 0.95),
    Field("faults.seed", "int", 2, "Seed of the faults.parameters_fraction draw", 0, 2**31 - 1),
    Field("controller.law", "str", "smrac", "The inner law on SMRAC's outer loop: smrac (the paper's); indi "
          "(incremental NDI: filtered rate derivative and surface positions, B of the known model); l1 (L1 adaptive "
          "augmentation of dynamic inversion); dynamic_inversion (SMRAC with adaptation off, as controller.adapt "
          "false); incremental_smrac (INDI's inner law with B_hat from a least-squares fit of the structured "
          "model to the filtered measurements: controller.rls_*); system spacecraft also mrp_feedback and "
          "mrp_steering (Basilisk's own laws, controller.mrp_*)", choices=LAW_CHOICES + SPACECRAFT_LAWS[2:]),
    Field("controller.indi_filter_rad_s", "float", 160.0, "INDI: natural frequency of the synchronised "
          "second-order filters on omega and the actuator positions (the aircraft's: bench/tune_laws.py's pick) "
          "[rad/s]", 1.0, 1e4),
    Field("controller.indi_filter_damping", "float", 0.7, "INDI: damping ratio of those filters", 0.1, 2.0),
    Field("controller.indi_surfaces", "str", "measured", "INDI: surface positions from the sensors (measured) "
          "or from the law's own model of the scenario's actuator (model: an airplane without surface sensors)",
          choices=("measured", "model")),
    Field("controller.rls_filter_rad_s", "float", 10.0, "incremental_smrac: natural frequency of the "
          "second-order filter on every signal of the model fit (rates, g, H, surfaces; bench/tune_laws.py's "
          "pick) [rad/s]", 1.0, 1e4),
    Field("controller.rls_forgetting", "float", 0.999, "incremental_smrac: the fit's forgetting factor per "
          "control step (memory about dt / (1 - factor): 10 s at 100 Hz; bench/tune_laws.py's pick)", 0.5, 1.0),
    Field("controller.rls_prior_fraction", "float", 0.3, "incremental_smrac: the fit's prior, how far (a "
          "fraction of each entry) the known model may be off", 1e-3, 10.0),
    Field("controller.rls_box_fraction", "float", 0.8, "incremental_smrac: B_hat stays within B_0 +- this "
          "fraction of |B_0| (below 1, no entry changes sign)", 0.0, 0.99),
    Field("controller.l1_bandwidth_rad_s", "float", 40.0, "L1: bandwidth w_c of the low-pass filter C(s) on the "
          "adaptive part; 40 is safe with any actuator, the _actuators and F-16 L1 configs fly bench/tune_laws.py's "
          "160, which loses control with an instantaneous actuator and the measured-surface predictor [rad/s]",
          0.1, 1e4),
    Field("controller.l1_predictor_pole_rad_s", "float", 3.0, "L1: pole a of the state predictor "
          "omega_hat' = -a (omega_hat - omega) + ...; with piecewise-constant adaptation sigma_hat settles at "
          "e^(-a T) of a constant uncertainty, so a T << 1 (bench/tune_laws.py's pick) [rad/s]", 0.1, 1e5),
    Field("controller.l1_predictor_input", "str", "measured", "L1: what drives the predictor's B0 delta: the "
          "measured surface positions, or the command (the classic form)", choices=("measured", "command")),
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
          "frozen, surfaces held, diagnostics ERROR) [s]", 1e-4, 3600.0),
    Field("controller.initial_estimates_file", "str", "", "Start from the A_hat, B_hat saved in this YAML "
          "(~/save_estimates) instead of the nominal model; empty = nominal"),
    Field("controller.save_estimates_file", "str", "estimates.yaml", "Where ~/save_estimates writes A_hat, B_hat "
          "(relative to the node's working directory)"),
    Field("controller.hedge", "bool", False, "Pseudo-control hedging: adapt on the error the actuator shortfall did "
          "not cause, regress on the measured surface positions"),
    Field("controller.e_mod", "float", 0.0, "e-modification: leakage e_mod |y| (Theta_hat - Theta_0)", 0.0, 1e4),
    Field("controller.normalize", "float", 0.0, "Normalised law: rates / (1 + kappa (|g|^2 + |u|^2)); 0 = off", 0.0, 1e6),
    Field("controller.box_fraction", "float", 0.0, "Projection bounds: adapted entries within Theta_0 +- fraction "
          "|Theta_0|; 0 = off", 0.0, 100.0),
    Field("controller.filter_bandwidth_rad_s", "float", 0.0, "Low-pass filter on the adaptive part of the command "
          "[rad/s]; 0 = off", 0.0, 1e4),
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
    Field("ros.expected_recorders", "int", 0, "Recorders every publisher waits for before the run starts", 0, 16),
    Field("ros.watchdog_s", "float", 10.0, "Wall-clock seconds without a peer's message before failing", 0.1, 3600.0),
    Field("ros.startup_timeout_s", "float", 60.0, "Wall-clock seconds to wait for the peers at startup (discovery) "
          "before failing", 1.0, 3600.0),
) + SPACECRAFT_SCHEMA
FIELDS: Dict[str, Field] = {f.key: f for f in SCHEMA}
# What the stack itself reads for every system (the loop, the nodes, run_all, the recorder): the rest of
# a system's keys are the ones its ``System.reads`` and ``System.fields`` name. A key a system does not
# read is refused when it is set to anything but its default (``unread_keys``): never silently ignored.
STACK_KEYS = ("system.name", "system.module", "scenario.name", "scenario.duration", "scenario.control_rate_hz",
              "plant.backend", "plant.real_time_factor", "reference.mode", "controller.mode", "controller.law",
              "ros.expected_recorders", "ros.watchdog_s", "ros.startup_timeout_s",
              # the controller node's own, for every system: lifecycle, timer mode's staleness, ~/save_estimates
              "controller.managed", "controller.max_input_age_s", "controller.save_estimates_file")
# the keys of the class's actuators, sensors and faults that the aircraft names its own way
CLASS_HARDWARE_ONLY = ("actuators.min", "actuators.max", "actuators.rate", "sensors.noise_sigma", "sensors.noise_omega",
                       "sensors.noise_eta", "sensors.noise_input", "sensors.bias_sigma", "sensors.bias_omega",
                       "sensors.bias_eta", "faults.parameters_fraction", "faults.seed")
# the aircraft reads every key but the spacecraft's and those
AIRCRAFT_READS = frozenset(k for k in FIELDS if k not in {f.key for f in SPACECRAFT_SCHEMA} | set(CLASS_HARDWARE_ONLY))
# the gains and faults with one entry per degree of freedom (per input): their length is the system's
PER_AXIS_KEYS = ("controller.Am_diag", "controller.R_diag", "controller.Gamma1_diag", "controller.Gamma2_diag",
                  "controller.dead_zone", "faults.effectiveness")
# Defaults that depend on the plant backend: JSBSim's F-16 flies with its actuators (first order,
# 20.2 rad/s; rate limits aileron 80, rudder 120, elevator 60 deg/s) and its surface ranges
# (aileron +-0.375, rudder +-0.524, elevator +-0.436 rad), unless the scenario sets them.
F16_RANGE_DEG = [21.486, 30.023, 24.981]
BACKEND_DEFAULTS: Dict[str, Dict[str, Any]] = {
    "jsbsim": {"actuators.bandwidth_rad_s": 20.2, "actuators.rate_dps": [80.0, 120.0, 60.0],
               "actuators.min_deg": [-v for v in F16_RANGE_DEG], "actuators.max_deg": list(F16_RANGE_DEG)}}
MAX_LAG_PER_SUBSTEP = 0.5        # actuator bandwidth x RK4 substep (the lag's stage sampling)


def _check(field: Field, value: Any) -> Any:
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


def check_field(field: Field, value: Any) -> Any:
    """``value`` validated against ``field`` (any system's key; ``ScenarioError`` naming it)."""
    return _check(field, value)


def fields_of(sc: "Scenario") -> Dict[str, Field]:
    """Every key ``sc`` takes: ``SCHEMA``'s and those of the plug-in its ``system.module`` names."""
    return dict(FIELDS, **_plugin_fields(sc.values)[0])


def check_value(key: str, value: Any, dof: int = 3) -> Any:
    """One key's value validated as in a scenario file (``ScenarioError`` naming the key); ``dof``: the
    degrees of freedom of the system flown (the length of ``PER_AXIS_KEYS``)."""
    if key not in FIELDS:
        raise ScenarioError(f"{key}: unknown scenario key (known: see smrac_ros.scenario.SCHEMA)")
    value = _check(FIELDS[key], value)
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
        values = {}
        plugin, dof = _plugin_fields(merged)
        for key in merged:
            if key not in FIELDS and key not in plugin:
                raise ScenarioError(f"{key}: unknown scenario key (known: see smrac_ros.scenario.SCHEMA)")
        defaults = BACKEND_DEFAULTS.get(merged.get("plant.backend", "structured"), {})
        for f in SCHEMA + tuple(plugin.values()):
            values[f.key] = _check(f, merged[f.key]) if f.key in merged else defaults.get(f.key, f.default)
        for key in PER_AXIS_KEYS:        # one number per degree of freedom of the system flown
            if key not in merged and key not in defaults:
                values[key] = [FIELDS[key].default[0]] * dof
            if len(values[key]) != dof:
                raise ScenarioError(f"{key}: expected {dof} numbers (one per degree of freedom of system "
                                    f"{values['system.name']}), got {len(values[key])}: {values[key]}")
        _check_consistency(values)
        _check_inputs(values)
        unread = unread_keys(values, merged, dof)
        if unread:
            key = unread[0]
            raise ScenarioError(f"{key}: system {values['system.name']} does not read this key, so "
                                f"{merged[key]!r} would change nothing; leave it out (the keys it reads: "
                                f"smrac_ros.scenario.keys_read)")
        return cls(values)

    @classmethod
    def from_yaml(cls, path, overrides: Optional[Dict[str, Any]] = None) -> "Scenario":
        """Read and validate a scenario file; ``overrides`` are flat keys."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
        return cls.from_yaml_text(text, str(path), overrides)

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


def _check_consistency(v: Dict[str, Any]) -> None:
    _check_system(v)
    if any(lo >= hi for lo, hi in zip(v["actuators.min_deg"], v["actuators.max_deg"])):
        raise ScenarioError(f"actuators.min_deg: must be below actuators.max_deg, got "
                            f"{v['actuators.min_deg']} / {v['actuators.max_deg']}")
    if v["controller.pitch_terms"] in ("hinges", "bias_hinges"):
        hinges = v["controller.pitch_hinges_deg"]
        if not hinges or len(set(hinges)) != len(hinges):
            raise ScenarioError(f"controller.pitch_hinges_deg: controller.pitch_terms {v['controller.pitch_terms']} "
                                f"needs one or more distinct breakpoints, got {hinges}")
    # the plant's RK4 samples the lagged surfaces at its stage times: they must resolve the lag
    h = 1.0 / (v["scenario.control_rate_hz"] * v["scenario.plant_substeps"])
    if v["actuators.bandwidth_rad_s"] * h > MAX_LAG_PER_SUBSTEP:
        need = math.ceil(v["actuators.bandwidth_rad_s"] / (v["scenario.control_rate_hz"] * MAX_LAG_PER_SUBSTEP))
        raise ScenarioError(f"actuators.bandwidth_rad_s: {v['actuators.bandwidth_rad_s']} rad/s is faster than "
                            f"{v['scenario.plant_substeps']} RK4 substeps at {v['scenario.control_rate_hz']} Hz resolve "
                            f"(bandwidth x substep <= {MAX_LAG_PER_SUBSTEP}); set scenario.plant_substeps >= {need}")
    if v["maneuver.roll_in_start"] + 2 * v["maneuver.roll_duration"] >= v["maneuver.duration"]:
        raise ScenarioError(f"maneuver.roll_duration: roll-in and roll-out ({v['maneuver.roll_duration']} s each, "
                            f"from {v['maneuver.roll_in_start']} s) do not fit in maneuver.duration "
                            f"{v['maneuver.duration']} s")


_SYSTEMS: Dict[str, Any] = {}          # per system.module / system.name, once a process
_READS: Dict[str, frozenset] = {}      # keys_read of each of them


def _system(values: Dict[str, Any]):
    """The System ``values`` flies (loaded once a process), or None for an unknown ``system.name``."""
    spec, name = values.get("system.module", ""), values.get("system.name", FIELDS["system.name"].default)
    ident = spec or name
    if ident not in _SYSTEMS:
        from smrac_ros import systems                # a plug-in may import this module
        if spec:
            _SYSTEMS[ident] = systems.load_module_system(spec)
        elif name in systems.SHIPPED:
            _SYSTEMS[ident] = systems.shipped(name)
        else:
            return None                              # _check_system names it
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


def _check_inputs(values: Dict[str, Any]) -> None:
    """``faults.stuck`` names one of the system's inputs."""
    system = _system(values)
    stuck = values["faults.stuck"]
    if system is not None and stuck != "none" and stuck not in system.input_labels:
        raise ScenarioError(f"faults.stuck: {stuck!r} is no input of system {system.name} "
                            f"(none, {', '.join(system.input_labels)})")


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


def _plugin_fields(merged: Dict[str, Any]) -> Tuple[Dict[str, Field], int]:
    """The keys of the plug-in ``system.module`` names (none without one; its name must be system.name's),
    and the degrees of freedom of the system flown (3 for the shipped ones)."""
    spec = merged.get("system.module", "")
    if not spec:
        return {}, 3
    from smrac_ros.systems import load_module_system      # a plug-in may import this module
    system = load_module_system(_check(FIELDS["system.module"], spec))
    name = merged.get("system.name", FIELDS["system.name"].default)
    if name != system.name:
        raise ScenarioError(f"system.name: {name!r}, but system.module {spec} is the system {system.name!r}")
    return {f.key: f for f in system.fields}, system.n


def _check_system(v: Dict[str, Any]) -> None:
    """The keys that only one system takes."""
    law, backend = v["controller.law"], v["plant.backend"]
    if v["system.module"]:
        from smrac_ros.systems.class_laws import law_choices
        laws = law_choices(_system(v))
        if law not in laws or backend != "structured":
            raise ScenarioError(f"controller.law, plant.backend: plug-in system {v['system.name']} flies "
                                f"{', '.join(laws)} on its own plants (structured), got {law!r} on {backend!r}")
        return
    if v["system.name"] not in SYSTEMS:
        raise ScenarioError(f"system.name: {v['system.name']!r} is none of {', '.join(SYSTEMS)} (a system of your "
                            "own: system.module)")
    if v["system.name"] == "spacecraft":
        from smrac_ros.systems.class_laws import law_choices        # its own and the class's laws
        laws = law_choices(_system(v))
        if law not in laws:
            raise ScenarioError(f"controller.law: {law!r} is an aircraft law; system spacecraft flies {', '.join(laws)}")
        if backend == "jsbsim":
            raise ScenarioError("plant.backend: jsbsim flies an aircraft; system spacecraft takes structured or basilisk")
        if v["spacecraft.track_start_s"] < v["spacecraft.slew_start_s"] + v["spacecraft.slew_duration_s"]:
            raise ScenarioError(f"spacecraft.track_start_s: {v['spacecraft.track_start_s']} s is inside the slew "
                                f"({v['spacecraft.slew_start_s']} + {v['spacecraft.slew_duration_s']} s)")
    else:
        if v["controller.saturation_freeze"]:
            raise ScenarioError("controller.saturation_freeze: true is a spacecraft option (system.name: spacecraft)")
        if law in SPACECRAFT_LAWS[2:]:
            raise ScenarioError(f"controller.law: {law!r} is a spacecraft law (Basilisk's); set system.name: spacecraft")
        if backend == "basilisk":
            raise ScenarioError("plant.backend: basilisk flies a spacecraft; set system.name: spacecraft")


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
