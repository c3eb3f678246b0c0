"""The spacecraft's run: its objects from a scenario, the sampled-data loop, and its metrics.

The loop is the class's (``smrac_ros.systems.run_system``, as the aircraft's ``run_sampled``): at
t_k = k dt_ns the law reads the plant's sigma, omega (and wheel speeds) and the reference sample
r(t_k), commands u_k, advances its estimates with u_k, and the plant integrates [t_k, t_k+1] with
u_k held. Basilisk's baselines (``controller.law`` mrp_feedback, mrp_steering) take the same place
in the same loop. ``SYSTEM`` is the spacecraft as a plug-in (``smrac_ros.systems.System``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Dict

import numpy as np

from smrac_ros.scenario import Scenario, ScenarioError
from smrac_ros.spacecraft import batch, keys
from smrac_ros.spacecraft import model as scm
from smrac_ros.spacecraft import mrp
from smrac_ros.spacecraft.controller import SpacecraftController
from smrac_ros.spacecraft.plant import SpacecraftPlant
from smrac_ros.systems.gains import GAIN_KEYS, gains
from smrac_ros.spacecraft.reference import SlewAndTrack
from smrac_ros.spacecraft import report
from smrac_ros.spacecraft.report import METRIC_KEYS, metrics
from smrac_ros.systems import RunObjects, System, RunRecord

RPM = 2.0 * math.pi / 60.0


@dataclass
class SpacecraftObjects:
    """What one run is made of."""

    known: scm.SpacecraftParams
    truth: scm.SpacecraftParams
    reference: SlewAndTrack
    plant: object
    controller: object
    x0: np.ndarray
    d_torque: np.ndarray


def error_deg(x, ref_vector) -> float:
    """The attitude error of one step: the principal angle of B relative to R [deg] (either MRP set)."""
    return math.degrees(mrp.error_angle(x[0:3], ref_vector[0:3]))


def _params(sc: Scenario, inertia) -> scm.SpacecraftParams:
    wheels = None
    if sc["spacecraft.wheels"]:
        wheels = scm.Wheels(np.eye(3), sc["spacecraft.wheel_js"], sc["spacecraft.wheel_torque_max_nm"],
                            sc["spacecraft.wheel_speed_max_rpm"] * RPM)
    return scm.SpacecraftParams(np.asarray(inertia, dtype=float), np.asarray(sc["spacecraft.torque_max_nm"], float), wheels)


def build(sc: Scenario) -> SpacecraftObjects:
    """The craft the law knows, the true one, the reference, the plant and the law of ``sc``."""
    if sc["system.name"] != "spacecraft":
        raise ScenarioError(f"system.name: {sc['system.name']!r}; smrac_ros.spacecraft flies 'spacecraft'")
    I_nom = np.asarray(sc["spacecraft.inertia"], dtype=float).reshape(3, 3)
    if not scm.is_physical_inertia(I_nom):
        raise ScenarioError(f"spacecraft.inertia: {sc['spacecraft.inertia']} is not a rigid body's inertia "
                            "(symmetric, positive definite, principal moments within the triangle inequality)")
    try:
        I_true = scm.perturbed_inertia(I_nom, sc["perturbation.fraction"], sc["perturbation.seed"])
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    known, truth = _params(sc, I_nom), _params(sc, I_true)
    ref = SlewAndTrack(sc["spacecraft.sigma_start"], sc["spacecraft.sigma_target"], sc["spacecraft.slew_start_s"],
                       sc["spacecraft.slew_duration_s"], np.radians(sc["spacecraft.track_rate_dps"]),
                       sc["spacecraft.track_start_s"], sc["spacecraft.track_ramp_s"])
    r0 = ref.sample(0.0)
    # initial errors: the craft turned from the reference by the rotation vector initial_errors.attitude_deg
    dC = mrp.dcm(mrp.from_axis_angle(np.radians(sc["initial_errors.attitude_deg"])))
    sigma0 = mrp.from_dcm(dC @ mrp.dcm(r0.sigma_r))
    omega0 = r0.omega_r + np.radians(sc["initial_errors.body_rates_dps"])
    x0 = np.concatenate([sigma0, omega0])
    d = np.asarray(sc["spacecraft.disturbance_nm"], dtype=float)
    dt = sc.dt_ns * 1e-9
    if sc["plant.backend"] == "basilisk":
        from smrac_ros.spacecraft.basilisk import BasiliskPlant
        plant = BasiliskPlant(truth, x0, d, dt, sc["scenario.plant_substeps"],
                              np.asarray(sc["spacecraft.wheel_speeds_rpm"], float) * RPM if truth.wheels else None)
    else:
        plant = SpacecraftPlant(truth, x0, d, sc["scenario.plant_substeps"],
                                np.asarray(sc["spacecraft.wheel_speeds_rpm"], float) * RPM if truth.wheels else None)
    law = sc["controller.law"]
    if law in ("mrp_feedback", "mrp_steering"):
        from smrac_ros.spacecraft.basilisk import BasiliskBaseline
        ctrl = BasiliskBaseline(law, known, dt, K=sc["controller.mrp_K"], P=sc["controller.mrp_P"],
                                Ki=sc["controller.mrp_Ki"], integral_limit=sc["controller.mrp_integral_limit"],
                                K1=sc["controller.mrp_K1"], K3=sc["controller.mrp_K3"],
                                omega_max=math.radians(sc["controller.mrp_omega_max_dps"]),
                                servo_Ki=sc["controller.servo_Ki"], servo_P=sc["controller.servo_P"],
                                servo_integral_limit=sc["controller.servo_integral_limit"])
    else:
        ctrl = SpacecraftController(known, gains(sc, _gains_cache()), dt, sc["controller.saturation_freeze"])
    return SpacecraftObjects(known, truth, ref, plant, ctrl, x0, d)


_GAINS: Dict[tuple, object] = {}


def _gains_cache() -> Dict[tuple, object]:
    """The process's SMRAC gains by their keys (a campaign's members share them; each costs a Lyapunov solve)."""
    if len(_GAINS) > 256:
        _GAINS.clear()
    return _GAINS


def run_objects(sc: Scenario) -> RunObjects:
    """``build`` as the generic loop takes it (``smrac_ros.systems.RunObjects``)."""
    o = build(sc)
    return RunObjects(o.plant, o.reference, o.controller, o.x0, scm.a_matrix(o.truth.inertia, o.d_torque, o.truth.wheels),
                      scm.b_matrix(o.truth.inertia, o.truth.wheels))


def _configure(system: System, sc: Scenario) -> System:
    """With wheels, eta is their speeds; the departure is ``scenario.departure_deg``."""
    eta_labels = ("Omega_1", "Omega_2", "Omega_3") if sc["spacecraft.wheels"] else ()
    return replace(system, eta_labels=eta_labels, departure=sc["scenario.departure_deg"])


# the class's keys build reads: SMRAC's gains, the plant's substeps and the departure (its own keys, keys.FIELDS,
# are the inertia's draw, the initial errors, spacecraft.* and Basilisk's laws' gains)
READS = GAIN_KEYS + ("scenario.plant_substeps", "scenario.departure_deg")

SYSTEM = System(name="spacecraft", sigma_labels=("sigma_1", "sigma_2", "sigma_3"),
                omega_labels=("omega_1", "omega_2", "omega_3"), eta_labels=(),
                units={"sigma": "MRP", "omega": "rad/s", "eta": "rad/s", "input": "N m"},
                input_name="torque", input_labels=("torque_1", "torque_2", "torque_3"),
                build=run_objects, error=error_deg, error_unit="deg", reads=READS, configure=_configure,
                describe=lambda sc: describe(sc),
                metrics=lambda rec: metrics(rec), metric_keys=METRIC_KEYS, laws=keys.LAWS, fields=keys.FIELDS, backends=keys.BACKENDS,
                check_scenario=keys.check, uncertainty=keys.UNCERTAINTY,
                fault_metric="peak_after_fault_deg",
                write_report=report.write_report, print_summary=report.print_summary,
                stack_plants=batch.SpacecraftPlants.of, errors=batch.errors_deg, reference_key=batch.reference_key)


def system() -> System:
    """The spacecraft as the registry loads it (``smrac_ros.systems.registry.SHIPPED``)."""
    return SYSTEM


def run(sc: Scenario) -> RunRecord:
    """The spacecraft in the generic sampled-data loop (``smrac_ros.systems.run_system``); a run
    whose attitude error passes ``scenario.departure_deg`` ends ``diverged``. With wheels, eta is
    their speeds."""
    from smrac_ros.systems.registry import run_sampled     # the shipped system, with the class's hardware
    return run_sampled(sc)


def describe(sc: Scenario) -> Dict[str, object]:
    """What a record's ``meta`` says of the run besides the loop's (the report reads ``track_start``)."""
    return {"law": sc["controller.law"], "backend": sc["plant.backend"], "track_start": sc["spacecraft.track_start_s"]}
