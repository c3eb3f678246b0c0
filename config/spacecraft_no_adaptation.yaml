# spacecraft_disturbed.yaml with adaptation off: dynamic inversion of the 30 %-wrong inertia, the baseline the
# adaptive law is compared with in the paper's way (its Figs. 8-10).
/**:
  ros__parameters:
    system: {name: spacecraft}
    scenario: {name: spacecraft_no_adaptation, duration: 600.0, control_rate_hz: 10.0, plant_substeps: 1, departure_deg: 45.0}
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
      law: smrac
      Am_diag: [-0.1, -0.1, -0.1]
      lam: 0.1
      R_diag: [1.0, 1.0, 1.0]
      Gamma1_diag: [1.0, 1.0, 1.0]
      Gamma2_diag: [0.1, 0.1, 0.1]
      adapt: false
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
