# The paper's law (controller.law: smrac), hedged and boxed, on the paper's Figs. 5-7 case (paper_disturbed.yaml)
# flown through the F-16's actuators. This was the shipped _actuators law before the incremental SMRAC
# (paper_disturbed_actuators.yaml) won the comparison; it keeps the 210-ms time-delay margin results.
# The actuator: a first-order lag of 20.2 rad/s and rate limits aileron 80, rudder 120, elevator
# 60 deg/s. The unhedged law diverges here; pseudo-control hedging (controller.hedge) keeps the adaptation from learning the
# actuator as model error, and a projection box of +-50 % around the nominal model (controller.box_fraction,
# the 30 % error fits inside it) stops the rare seed that still runs away (manual: "Actuator dynamics and
# time delay").
/**:
  ros__parameters:
    scenario: {name: smrac_actuators, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
    aircraft: {parameter_set: A}
    perturbation: {fraction: 0.3, seed: 1, mode: uniform, include_well_known: false}
    initial_errors: {attitude_deg: [5.0, 3.0, -5.0], body_rates_dps: [5.0, -3.0, 2.0], air_data_deg: [1.0, -1.0]}
    disturbance: {accel_dps2: [6.0, 6.0, 6.0]}
    actuators: {bandwidth_rad_s: 20.2, delay_steps: 0, rate_dps: [80.0, 120.0, 60.0]}
    controller:
      law: smrac
      Am_diag: [-3.0, -3.0, -3.0]
      lam: 1.5
      R_diag: [1.0, 1.0, 1.0]
      Gamma1_diag: [1000.0, 1000.0, 1000.0]
      Gamma2_diag: [10000.0, 10000.0, 10000.0]
      adapt: true
      nu: 0.01
      dead_zone: [0.04, 0.04, 0.04]
      b_floor: 0.0
      hedge: true
      box_fraction: 0.5
    maneuver: {load_factor: 9.0, heading_change_deg: 180.0, roll_in_start: 1.0, roll_duration: 2.0, duration: 20.0}
