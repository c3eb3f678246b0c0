# The shipped law (the incremental SMRAC, as paper_disturbed_actuators.yaml) on the paper's Figs. 2-4 case
# (paper_ideal.yaml: the 30 % parameter error, no initial-condition error, no disturbance) through the F-16's
# actuators. The paper's hedged law on this case is smrac_ideal_actuators.yaml.
/**:
  ros__parameters:
    scenario: {name: paper_ideal_actuators, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
    aircraft: {parameter_set: A}
    perturbation: {fraction: 0.3, seed: 1, mode: uniform, include_well_known: false}
    initial_errors: {attitude_deg: [0.0, 0.0, 0.0], body_rates_dps: [0.0, 0.0, 0.0], air_data_deg: [0.0, 0.0]}
    disturbance: {accel_dps2: [0.0, 0.0, 0.0]}
    actuators: {bandwidth_rad_s: 20.2, delay_steps: 0, rate_dps: [80.0, 120.0, 60.0]}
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
      adapt: true
      nu: 0.0
      dead_zone: [0.0, 0.0, 0.0]
      b_floor: 0.0
      hedge: true
      box_fraction: 0.5
    maneuver: {load_factor: 9.0, heading_change_deg: 180.0, roll_in_start: 1.0, roll_duration: 2.0, duration: 20.0}
