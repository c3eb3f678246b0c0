# spacecraft_disturbed_wheels.yaml under Basilisk's own mrpSteering + rateServoFullNonlinear, the servo wheel-aware
# (the wheels' axes, spin inertias and limits and their measured speeds connected), called each period in the same
# loop, told the same 30 %-wrong inertia, on Basilisk's wheels. Gains of bench/tune_spacecraft.py --config
# spacecraft_disturbed_wheels.yaml (doc/results/spacecraft_tuning_wheels.md): K1 = 4 lambda = 0.4 (SMRAC's bandwidth),
# K3 and omega_max as Basilisk's example, the servo P 2880 (m = 16) and Ki 100 from its grid on seeds 1000-1009
# (the grid extended to m = 32, which scored worse). SMRAC's keys below are unused. Manual: "The spacecraft".
/**:
  ros__parameters:
    system: {name: spacecraft}
    scenario: {name: spacecraft_mrp_steering_wheels, duration: 900.0, control_rate_hz: 10.0, plant_substeps: 1, departure_deg: 45.0}
    plant: {backend: basilisk}
    perturbation: {fraction: 0.3, seed: 1}
    initial_errors: {attitude_deg: [5.0, -5.0, 5.0], body_rates_dps: [0.1, -0.1, 0.1]}
    spacecraft:
      inertia: [900.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 600.0]
      torque_max_nm: [1.0, 1.0, 1.0]
      disturbance_nm: [0.05, -0.05, 0.02]
      sigma_start: [0.1, 0.2, -0.3]
      sigma_target: [-0.3, 0.4, 0.2]
      slew_start_s: 10.0
      slew_duration_s: 300.0
      track_start_s: 400.0
      track_ramp_s: 30.0
      track_rate_dps: [0.2, -0.1, 0.3]
      wheels: true
      wheel_js: 0.1
      wheel_torque_max_nm: 0.2
      wheel_speed_max_rpm: 6000.0
      wheel_speeds_rpm: [0.0, 0.0, 0.0]
    controller:
      law: mrp_steering
      mrp_K1: 0.4
      mrp_K3: 0.75
      mrp_omega_max_dps: 1.0
      servo_P: 2880.0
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
