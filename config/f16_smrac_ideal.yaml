# The paper's law (controller.law: smrac) on the paper's 9-g, 180-deg level turn on JSBSim's F-16
# (plant.backend: jsbsim; manual: "JSBSim's F-16 as the plant"),
# no initial-condition errors, no disturbance: the airframe's own structure is the only mismatch. The
# controller knows the F-16's identified model with the paper's 30 % error (and the reference is
# designed on it); the F-16's actuators (20.2 rad/s, rate limits 80/120/60 deg/s) are the backend's
# defaults. Hedged law with the +-50 % projection box, as the _actuators configs.
/**:
  ros__parameters:
    scenario: {name: f16_smrac_ideal, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
    plant: {backend: jsbsim}
    flight: {altitude_ft: 5000.0, airspeed_fps: 900.0}
    perturbation: {fraction: 0.3, seed: 1, mode: uniform, include_well_known: false}
    initial_errors: {attitude_deg: [0.0, 0.0, 0.0], body_rates_dps: [0.0, 0.0, 0.0], air_data_deg: [0.0, 0.0]}
    disturbance: {accel_dps2: [0.0, 0.0, 0.0]}
    controller:
      law: smrac
      Am_diag: [-3.0, -3.0, -3.0]
      lam: 1.5
      R_diag: [1.0, 1.0, 1.0]
      Gamma1_diag: [1000.0, 1000.0, 1000.0]
      Gamma2_diag: [10000.0, 10000.0, 10000.0]
      adapt: true
      nu: 0.0
      dead_zone: [0.0, 0.0, 0.0]
      b_floor: 0.0
      hedge: true
      box_fraction: 0.5
    maneuver: {load_factor: 9.0, heading_change_deg: 180.0, roll_in_start: 1.0, roll_duration: 2.0, duration: 20.0}
