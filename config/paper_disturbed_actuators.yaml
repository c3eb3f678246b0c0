# The shipped law through the F-16's actuators, on the paper's Figs. 5-7 case (paper_disturbed.yaml): the
# incremental SMRAC (controller.law: incremental_smrac), the law that won the comparison with the practitioners' laws (manual:
# "Against the laws practitioners use"; the paper's hedged law is smrac_actuators.yaml). SMRAC's outer loop
# (A_m, lambda) and structured model; INDI's inner law u = delta_f + B_hat^-1 (nu - omega_dot_f) (its filters as
# indi_actuators.yaml); B_hat from a recursive least-squares fit of the structured model
# omega_dot_f - H_f = A g_f + B delta_f + d to the filtered measurements (controller.rls_*: bench/tune_laws.py's
# pick on seeds 1000-1009, flight-grade sensors, its tie broken on 120 dispersed members of master seed 777
# that no comparison evaluates). The actuator: a 20.2 rad/s lag and rate limits aileron 80, rudder 120,
# elevator 60 deg/s. The gradient law's adaptation keys below are kept for controller.law: smrac and unused.
/**:
  ros__parameters:
    scenario: {name: paper_disturbed_actuators, duration: 20.0, control_rate_hz: 100.0, plant_substeps: 4}
    aircraft: {parameter_set: A}
    perturbation: {fraction: 0.3, seed: 1, mode: uniform, include_well_known: false}
    initial_errors: {attitude_deg: [5.0, 3.0, -5.0], body_rates_dps: [5.0, -3.0, 2.0], air_data_deg: [1.0, -1.0]}
    disturbance: {accel_dps2: [6.0, 6.0, 6.0]}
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
      nu: 0.01
      dead_zone: [0.04, 0.04, 0.04]
      b_floor: 0.0
      hedge: true
      box_fraction: 0.5
    maneuver: {load_factor: 9.0, heading_change_deg: 180.0, roll_in_start: 1.0, roll_duration: 2.0, duration: 20.0}
