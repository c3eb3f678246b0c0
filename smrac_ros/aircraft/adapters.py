"""The airplane's objects as the class's loop sees them: x = (sigma, omega) = (phi, theta, psi, p, q,
r), eta = (alpha, beta), the input the three surfaces [rad].

The airplane's own objects (``smrac_ros.aircraft.build``: the 8-state plant with its actuators, the
laws, the held-input reference) keep their 8-state vector (its sensors and laws take the class's view already);
this small adapter gives the loop its view of the plant, number for number.
"""

from __future__ import annotations

import math

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.systems.system import RunObjects

FIRST_ETA = 6        # the airplane's state vector: sigma (3), omega (3), then eta = alpha, beta


def attitude_error_deg(x, ref_vector) -> float:
    """The error of one step: the largest Euler-angle error [deg] (what ``scenario.departure_deg`` bounds)."""
    return math.degrees(float(np.max(np.abs(np.asarray(x[0:3]) - ref_vector[0:3]))))


class AirframePlant:
    """The airplane's plant (structured or JSBSim) as the loop sees it: x = sigma, omega; eta = alpha, beta;
    applied = the surface positions."""

    def __init__(self, plant) -> None:
        self.inner = plant

    @property
    def eta(self) -> np.ndarray:
        return self.inner.x[FIRST_ETA:].copy()

    @property
    def applied(self) -> np.ndarray:
        return self.inner.surfaces

    def step(self, u, dt: float) -> np.ndarray:
        self.inner.step(u, dt)
        return self.inner.x[0:FIRST_ETA].copy()

    def last_command(self, u, dt: float) -> None:
        """The command stamped at the end of the run: the actuators take it (no step follows)."""
        self.inner.actuate(u, dt)

    @property
    def u_min(self) -> list:
        return self.inner.surface_min

    @property
    def u_max(self) -> list:
        return self.inner.surface_max


def run_objects(sc, cache=None, objects=None) -> RunObjects:
    """The run as the class's loop takes it: ``smrac_ros.aircraft.build.build(sc, cache)``'s objects
    (or ``objects``, already built) behind the adapters; ``own`` keeps them."""
    if objects is None:
        from smrac_ros.aircraft.build import build
        objects = build(sc, cache)
    o = objects
    return RunObjects(AirframePlant(o.plant), o.maneuver, o.controller, o.plant.x[0:FIRST_ETA].copy(),
                      ac.a_matrix(o.truth), ac.b_matrix(o.truth), sensors=o.sensors, own=o,
                      meta={"roll_out_start": o.maneuver.roll_out_start},
                      regressor_labels=ac.regressor_labels(o.nominal))


def air_data(objects, x, eta) -> tuple:
    """/aircraft/air_data's numbers: alpha, beta as measured, the true airspeed [ft/s]."""
    return ((float(eta[0]), float(eta[1]), float(objects.own.plant.airspeed)),)


def describe(sc) -> dict:
    """What a record's ``meta`` says of the run besides the loop's: the limit its status was judged on,
    and the maneuver's roll-in (with the objects' roll-out time, the report's phases)."""
    return {"departure_deg": sc["scenario.departure_deg"], "roll_in_start": sc["maneuver.roll_in_start"],
            "roll_duration": sc["maneuver.roll_duration"]}
