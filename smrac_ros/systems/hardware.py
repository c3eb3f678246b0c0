"""The class's actuators, sensors and faults on any system (``System.hardware == "class"``): the
``actuators.*``, ``sensors.*`` and ``faults.*`` keys over the system's labels and input vector, in
its own units, put around the objects its ``build`` returns (:func:`equip`).

A system with ``hardware == "own"`` has its own, with its own keys, inside its plant (and its batched
engine, if any); every other system gets these, and reads their keys.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from smrac_ros.errors import ScenarioError
from smrac_ros.systems.actuators import ActuatedInput, ActuatedSystemPlant, InputFault
from smrac_ros.systems.sensors import ClassSensors

ACTUATOR_KEYS = ("actuators.min", "actuators.max", "actuators.rate", "actuators.bandwidth_rad_s", "actuators.delay_steps",
                 "actuators.delay_fraction", "actuators.gain")
SENSOR_KEYS = ("sensors.noise_sigma", "sensors.noise_omega", "sensors.noise_eta", "sensors.noise_input",
               "sensors.bias_sigma", "sensors.bias_omega", "sensors.bias_eta", "sensors.latency_steps", "sensors.seed")
FAULT_KEYS = ("faults.time_s", "faults.effectiveness", "faults.stuck", "faults.parameters_fraction", "faults.seed")
START_KEYS = ("controller.initial_estimates_file",)
# what a system of the class's hardware reads besides its own keys (``smrac_ros.scenario.keys_read``)
HARDWARE_KEYS = ACTUATOR_KEYS + SENSOR_KEYS + FAULT_KEYS + START_KEYS


def equip(system, sc, objects):
    """``objects`` (a ``RunObjects`` of ``system``) with the scenario's actuators, faults and sensors.

    With every key at its default the objects come back as they are (a run stays bit for bit the bare
    system's). The law is told the actuators' position limits (``SmracController.limit_inputs``), and
    starts from ``controller.initial_estimates_file`` when one is given.
    """
    o = objects
    if sc["controller.initial_estimates_file"]:
        _start_from_saved_estimates(sc, o.controller)
    rate, lo, hi = actuator_limits(system, sc)
    bandwidth, delay = sc["actuators.bandwidth_rad_s"], delay_steps(sc)
    fault = _fault(system, sc, o)
    gain = [float(g) for g in sc["actuators.gain"]]       # the scenario has checked one per input
    moves = bandwidth > 0 or delay > 0 or any(math.isfinite(v) for v in rate + lo + hi) or any(g != 1.0 for g in gain)
    plant = o.plant
    if moves or fault is not None:
        if bandwidth > 0 and getattr(plant, "whole_periods", False):
            raise ScenarioError(f"actuators.bandwidth_rad_s: {bandwidth}: the {sc['plant.backend']} plant of system "
                                f"{system.name} steps whole control periods, so a lag cannot move inside one; "
                                "an instantaneous actuator (0) with limits and delay works")
        plant = ActuatedSystemPlant(plant, rate, lo, hi, sc["scenario.plant_substeps"], bandwidth, delay, fault)
        plant.gain = gain if any(g != 1.0 for g in gain) else None
        if any(math.isfinite(v) for v in lo + hi):
            law = o.controller if hasattr(o.controller, "limit_inputs") else getattr(o.controller, "estimates", None)
            if hasattr(law, "limit_inputs"):
                law.limit_inputs(lo, hi)
    sensors = _sensors(system, sc, o)
    if sensors is not None and o.sensors is not None:
        raise ScenarioError(f"sensors.*: system {system.name}'s build gives its own sensors; leave the class's keys out")
    if plant is o.plant and sensors is None:
        return o
    meta = o.meta if fault is None else dict(o.meta, fault_time=fault.step * sc.dt_ns * 1e-9)   # the metrics' after-fault part
    return replace(o, plant=plant, sensors=sensors if sensors is not None else o.sensors, meta=meta)


def delay_steps(sc) -> float:
    """The actuators' transport delay [control steps]: ``actuators.delay_steps`` and its fraction
    ``actuators.delay_fraction`` (``ActuatorModel``)."""
    return sc["actuators.delay_steps"] + sc["actuators.delay_fraction"]


def actuator_limits(system, sc):
    """(rate, lo, hi), one per input channel, of the scenario's ``actuators.rate``, ``min`` and ``max``
    (inf where none)."""
    labels = system.input_labels
    channels = f"one per channel: {', '.join(labels)}"
    rate = [r if r > 0 else math.inf for r in per_label("actuators.rate", sc["actuators.rate"], labels, channels, 0.0)]
    lo = per_label("actuators.min", sc["actuators.min"], labels, channels, -math.inf)
    hi = per_label("actuators.max", sc["actuators.max"], labels, channels, math.inf)
    if any(a >= b for a, b in zip(lo, hi)):
        raise ScenarioError(f"actuators.min: must be below actuators.max channel by channel, got {lo} / {hi}")
    return rate, lo, hi


def actuated_input(system, sc) -> ActuatedInput:
    """A copy of the scenario's actuators (delay, lag, rate and position limits; no fault) for a law that
    models its input positions (``controller.indi_inputs: model``)."""
    return ActuatedInput(*actuator_limits(system, sc), sc["scenario.plant_substeps"], sc["actuators.bandwidth_rad_s"],
                         delay_steps(sc))


def _fault(system, sc, o):
    """The scenario's ``InputFault``, or None when ``faults.*`` change nothing."""
    # the scenario has checked both against the system: one effectiveness per input, stuck one of its labels
    eff = list(sc["faults.effectiveness"])
    stuck_label, fraction = sc["faults.stuck"], sc["faults.parameters_fraction"]
    stuck = None if stuck_label == "none" else system.input_labels.index(stuck_label)
    if all(e == 1.0 for e in eff) and stuck is None and fraction == 0.0:
        return None
    delta_A = delta_B = None
    if fraction > 0.0:
        if not hasattr(o.plant, "damage"):
            raise ScenarioError(f"faults.parameters_fraction: the {sc['plant.backend']} plant of system {system.name} "
                                "cannot be damaged (it has no damage(delta_A, delta_B))")
        delta_A, delta_B = damage_draw(o.A_true, o.B_true, fraction, sc["faults.seed"])
    step = int(math.ceil(sc["faults.time_s"] * 1e9 / sc.dt_ns - 1e-9))
    return InputFault(step, eff, stuck, delta_A, delta_B)


def damage_draw(A, B, fraction: float, seed: int):
    """(delta_A, delta_B): every nonzero entry of the truth's A and B times fraction U(-1, 1), drawn
    from ``seed`` (A's entries row by row, then B's)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    xi = np.random.default_rng(seed).uniform(-1.0, 1.0, A.size + B.size)
    return fraction * xi[:A.size].reshape(A.shape) * A, fraction * xi[A.size:].reshape(B.shape) * B


def _sensors(system, sc, o):
    """The scenario's ``ClassSensors``, or None when ``sensors.*`` change nothing."""
    n_eta = len(np.asarray(o.plant.eta))
    eta_labels = system.eta_labels if len(system.eta_labels) == n_eta else tuple(f"eta_{i + 1}" for i in range(n_eta))
    groups = {"sigma": system.sigma_labels, "omega": system.omega_labels, "eta": eta_labels, "input": system.input_labels}
    what = {g: f"the group, or one each for {', '.join(labels) or 'no channel'}" for g, labels in groups.items()}
    noise = {g: per_label(f"sensors.noise_{g}", sc[f"sensors.noise_{g}"], groups[g], what[g]) for g in groups}
    bias = {g: per_label(f"sensors.bias_{g}", sc[f"sensors.bias_{g}"], groups[g], what[g]) for g in ("sigma", "omega", "eta")}
    if not any(any(v) for v in list(noise.values()) + list(bias.values())) and sc["sensors.latency_steps"] == 0:
        return None
    return ClassSensors(system.n, n_eta, len(system.input_labels), noise, bias, sc["sensors.latency_steps"],
                        sc["sensors.seed"])


def _start_from_saved_estimates(sc, controller) -> None:
    """The law's estimates start from ``controller.initial_estimates_file`` (``~/save_estimates``'s file);
    ``~/reset_estimates`` still goes back to the known model."""
    from smrac_ros.systems.estimates import EstimatesFileError, load_estimates
    key = "controller.initial_estimates_file"
    law = getattr(controller, "estimates", None)
    if not hasattr(law, "reset_estimates") or not hasattr(law, "A_hat"):
        raise ScenarioError(f"{key}: controller.law {sc['controller.law']} does not start from saved estimates")
    try:
        A, B = load_estimates(sc[key], law.A_hat.shape[1], *law.B_hat.shape)
        law.reset_estimates(A, B)
    except (EstimatesFileError, ValueError) as exc:
        raise ScenarioError(f"{key}: {exc}") from None


def per_label(key: str, value, labels, what: str, empty: float = None) -> list:
    """A per-channel key's value as one number per label: one number for all of them, or one each (``what``
    says which, in the error), and, where ``empty`` is given, an empty list as ``empty`` each
    (``ScenarioError`` naming the key otherwise)."""
    value = [float(v) for v in value]
    if not value and empty is not None:
        return [empty] * len(labels)
    if len(value) == 1:
        return value * len(labels)
    if len(value) != len(labels):
        raise ScenarioError(f"{key}: expected 1 or {len(labels)} numbers ({what}), got {len(value)}: {value}")
    return value
