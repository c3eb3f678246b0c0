# The paper's law with adaptation off (controller.law: smrac; the Figs. 8-10 baseline, paper_no_adaptation.yaml)
# flown through the F-16's actuators: a first-order lag of 20.2 rad/s and rate limits aileron 80, rudder 120,
# elevator 60 deg/s.
/**:
  ros__parameters:
    scenario: {name: smrac_no_adaptation_actuators, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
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
      adapt: false
      nu: 0.01
      dead_zone: [0.04, 0.04, 0.04]
      b_floor: 0.0
    maneuver: {load_factor: 9.0, heading_change_deg: 180.0, roll_in_start: 1.0, roll_duration: 2.0, duration: 20.0}
