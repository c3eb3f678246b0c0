# spacecraft_disturbed.yaml under Basilisk's mrpSteering followed by rateServoFullNonlinear (controller.law:
# mrp_steering), called each period in the same loop, told the same 30 %-wrong inertia. Gains of
# bench/tune_spacecraft.py: SMRAC's bandwidth for the outer loop (K1 = 4 lambda = 0.4; K3 and omega_max as
# Basilisk's example), then the rate servo's P = m (lambda + a) I_max and Ki from its grid on seeds 1000-1009
# (m 8: P 1440, Ki 100), its integral bound 1000 (Basilisk's 2 / Ki x 0.1 caps it below the disturbance).
# Basilisk's example: K1 0.05, K3 0.75, omega_max 1 deg/s, servo Ki 5, P 150 (the schema's defaults).
# SMRAC's keys below are unused. Manual: "The spacecraft".
/**:
  ros__parameters:
    system: {name: spacecraft}
    scenario: {name: spacecraft_mrp_steering, duration: 600.0, control_rate_hz: 10.0, plant_substeps: 1, departure_deg: 45.0}
    plant: {backend: basilisk}
    perturbation: {fraction: 0.3, seed: 1}
    initial_errors: {attitude_deg: [5.0, -5.0, 5.0], body_rates_dps: [0.1, -0.1, 0.1]}
    spacecraft:
      inertia: [900.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 600.0]
      torque_max_nm: [1.0, 1.0, 1.0]
      disturbance_nm: [0.25, -0.25, 0.1]
      sigma_start: [0.1, 0.2, -0.3]
      sigma_target: [-0.3, 0.4, 0.2]
      slew_start_s: 10.0
      slew_duration_s: 120.0
      track_start_s: 200.0
      track_ramp_s: 30.0
      track_rate_dps: [0.2, -0.1, 0.3]
    controller:
      law: mrp_steering
      mrp_K1: 0.4
      mrp_K3: 0.75
      mrp_omega_max_dps: 1.0
      servo_P: 1440.0
      servo_Ki: 100.0
      servo_integral_limit: 1000.0
      Am_diag: [-0.1, -0.1, -0.1]
      lam: 0.1
      R_diag: [1.0, 1.0, 1.0]
      Gamma1_diag: [1.0, 1.0, 1.0]
      Gamma2_diag: [0.1, 0.1, 0.1]
      adapt: true
      nu: 0.0
      dead_zone: [0.0, 0.0, 0.0]
      saturation_freeze: true
      box_fraction: 0.5         # B_hat within B_0 +- 50 % of the inverse inertia (the spacecraft boxes B only)
      # the class's laws on this outer loop (controller.law: indi, l1, incremental_smrac, adaptive_indi,
      # rls_indi), as bench/tune_spacecraft.py picked them on seeds 1000-1009 for this 10-Hz loop
      indi_filter_rad_s: 2.0
      l1_predictor_pole_rad_s: 0.003
      l1_bandwidth_rad_s: 3.0
      rls_filter_rad_s: 10.0
      rls_forgetting: 0.98
      lms_gain: 1.0
      rls_indi_forgetting: 0.999
      # the adaptive INDIs learn from INDI's own pair: at 2 rad/s and 10 Hz it is well inside the sample rate
      # (the aircraft's 160 rad/s at 100 Hz is not, and they fly pairs of their own there)
      lms_filter_rad_s: 0.0
      rls_indi_filter_rad_s: 0.0
