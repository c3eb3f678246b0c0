# spacecraft_no_adaptation.yaml with three balanced reaction wheels (spin axes the body axes, J_s 0.1 kg m^2,
# an HR16's 0.2 N m and 6000 rpm) in place of the torquer; the hub inertia includes them. Flown on Basilisk
# (plant.backend: basilisk: its hub with a ReactionWheelStateEffector, equal to our RK4 plant step for step,
# test_spacecraft_basilisk.py). Sized to the wheels: the slew takes
# 300 s (to stay inside the wheels' 0.2 N m) and the tracking starts at 400 s; the disturbance is a fifth of the hub
# case's (0.05 / -0.05 / 0.02 N m): a constant torque fills the wheels' momentum (0.25 N m would pass their
# 63 N m s at 6000 rpm in 250 s; no momentum dumping is modelled).
/**:
  ros__parameters:
    system: {name: spacecraft}
    scenario: {name: spacecraft_no_adaptation_wheels, duration: 900.0, control_rate_hz: 10.0, plant_substeps: 1, departure_deg: 45.0}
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
