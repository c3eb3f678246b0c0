# f16_disturbed.yaml with the learning off (controller.adapt: false): INDI on the 30 %-wrong identified
# model, the baseline that says what learning B buys. The paper's law without adaptation: f16_smrac_no_adaptation.yaml.
/**:
  ros__parameters:
    scenario: {name: f16_no_adaptation, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
    plant: {backend: jsbsim}
    flight: {altitude_ft: 5000.0, airspeed_fps: 900.0}
    perturbation: {fraction: 0.3, seed: 1, mode: uniform, include_well_known: false}
    initial_errors: {attitude_deg: [5.0, 3.0, -5.0], body_rates_dps: [5.0, -3.0, 2.0], air_data_deg: [1.0, -1.0]}
    disturbance: {accel_dps2: [6.0, 6.0, 6.0]}
    controller:
      law: incremental_smrac
      indi_filter_rad_s: 160.0
      indi_filter_damping: 0.7
      indi_surfaces: measured
      rls_filter_rad_s: 10.0
      rls_forgetting: 0.999
      rls_prior_fraction: 0.3
      rls_box_fraction: 0.8
      Am_diag: [-3.0, -3.0, -3.0]
      lam: 1.5
      R_diag: [1.0, 1.0, 1.0]
      Gamma1_diag: [1000.0, 1000.0, 1000.0]
      Gamma2_diag: [10000.0, 10000.0, 10000.0]
      adapt: false
      nu: 0.01
      dead_zone: [0.04, 0.04, 0.04]
      b_floor: 0.0
      hedge: true
      box_fraction: 0.5
    maneuver: {load_factor: 9.0, heading_change_deg: 180.0, roll_in_start: 1.0, roll_duration: 2.0, duration: 20.0}
