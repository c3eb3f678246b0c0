# The comparison on JSBSim's F-16 (f16_disturbed.yaml: its own aerodynamics, engine and actuators; the laws
# know the identified model with the paper's 30 % error) with the flight-grade sensor preset and the paper's
# dispersions. JSBSim's instances step one by one under the batched law (about 0.5 s a 20-s member once its
# reference is cached), and the comparison flies each member about 40 times per law (the campaign, two margin
# bisections, eight fault cases, the six-point sweep). The manual gives how long these 24 members took, and why
# 200 (--runs 200) take about five hours of this machine's two cores.
#   scripts/campaign --config config/compare_f16.yaml --compare smrac,indi,l1,dynamic_inversion,incremental_smrac
campaign:
  name: compare_f16
  base: [f16_disturbed.yaml, sensors_flight_grade.yaml]
  overrides:                       # each law as its F-16 config ships it (bench/tune_laws.py's picks)
    controller.indi_filter_rad_s: 160.0
    controller.l1_predictor_pole_rad_s: 3.0
    controller.l1_bandwidth_rad_s: 160.0
  runs: 24
  master_seed: 20261218
  sampler: random
  rank_by: all.attitude.peak
  worst_k: 0
  tdm_max_extra_steps: 40
  tdm_resolution_s: 0.001          # the input delay on a 1-ms grid (the sensor latency in whole steps)
dispersions:
  perturbation.seed: {dist: seed}
  sensors.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.body_rates_dps: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.air_data_deg: {dist: uniform, low: -1.0, high: 1.0}
  disturbance.accel_dps2: {dist: direction}
criteria:
  - {metric: departed, max: 0}
  - {metric: all.attitude.peak, max: 8.0}
