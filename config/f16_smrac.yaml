# The paper's law (controller.law: smrac) on the paper's disturbed case on JSBSim's F-16; the shipped F-16 law
# before the incremental SMRAC (f16_disturbed.yaml). The case (plant.backend: jsbsim): its initial-condition
# errors and 6 deg/s^2 disturbance on each axis, the controller knowing the identified model with a 30 % error,
# through the F-16's actuators (the backend's defaults). Hedged law with the +-50 % projection box.
/**:
  ros__parameters:
    scenario: {name: f16_smrac, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
    plant: {backend: jsbsim}
    flight: {altitude_ft: 5000.0, airspeed_fps: 900.0}
    perturbation: {fraction: 0.3, seed: 1, mode: uniform, include_well_known: false}
    initial_errors: {attitude_deg: [5.0, 3.0, -5.0], body_rates_dps: [5.0, -3.0, 2.0], air_data_deg: [1.0, -1.0]}
    disturbance: {accel_dps2: [6.0, 6.0, 6.0]}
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
