"""The spacecraft's own scenario keys (its ``System.fields``): its model, reference and Basilisk's laws' gains,
with its laws and backends and the checks of its keys.

``perturbation.*`` and ``initial_errors.*`` are the spacecraft's own here (the inertia's draw; the attitude's
error as a rotation vector), as the airplane has keys of the same names for its own things.
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

from smrac_ros.scenario import Field, ScenarioError

LAWS = ("smrac", "dynamic_inversion", "mrp_feedback", "mrp_steering")   # the class's two, Basilisk's own two
BACKENDS = ("structured", "basilisk")     # our RK4 hub, Basilisk's Spacecraft hub (smrac_ros.spacecraft.basilisk)
UNCERTAINTY = "perturbation.fraction=0.1,0.2,0.3,0.4,0.5,0.6"     # campaign --compare's default sweep

FIELDS: Tuple[Field, ...] = (
    Field("perturbation.fraction", "float", 0.3, "Inertia error of the true craft: each principal moment "
          "off by fraction U(-1,1), the principal axes turned by up to fraction x 30 deg", 0.0, 0.95),
    Field("perturbation.seed", "int", 1, "Seed of the inertia draw", 0, 2**31 - 1),
    Field("initial_errors.attitude_deg", "floats", [0.0, 0.0, 0.0], "The craft's attitude at t=0 turned from the "
          "reference by this rotation vector [deg]", -90.0, 90.0, 3),
    Field("initial_errors.body_rates_dps", "floats", [0.0, 0.0, 0.0], "omega plant minus reference at t=0 [deg/s]",
          -180.0, 180.0, 3),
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


def check(v: Dict[str, Any]) -> None:
    """The spacecraft's keys together: the tracking starts after the slew (``ScenarioError`` naming the key)."""
    if v["spacecraft.track_start_s"] < v["spacecraft.slew_start_s"] + v["spacecraft.slew_duration_s"]:
        raise ScenarioError(f"spacecraft.track_start_s: {v['spacecraft.track_start_s']} s is inside the slew "
                            f"({v['spacecraft.slew_start_s']} + {v['spacecraft.slew_duration_s']} s)")
