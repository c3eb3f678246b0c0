# compare_actuators.yaml with the low-cost MEMS sensor preset (config/sensors_mems.yaml: 5-10x the flight-grade
# noise, larger biases, 20 ms of latency) in place of the flight-grade one: the same members, the same draws.
# The surface-activity columns are its point (sensor noise drives the surfaces):
#   scripts/campaign --config config/compare_actuators_mems.yaml --compare smrac,indi,l1,dynamic_inversion,incremental_smrac,adaptive_indi,rls_indi
campaign:
  name: compare_actuators_mems
  base: [paper_disturbed_actuators.yaml, sensors_mems.yaml]
  overrides:                       # each law as its _actuators config ships it (bench/tune_laws.py's picks)
    controller.indi_filter_rad_s: 160.0
    controller.l1_predictor_pole_rad_s: 3.0
    controller.l1_bandwidth_rad_s: 160.0
  runs: 1000
  master_seed: 20261218
  sampler: random
  rank_by: all.attitude.peak
  worst_k: 0
  tdm_max_extra_steps: 40          # both margins search 0 .. 400 ms
  tdm_resolution_s: 0.001          # the input delay on a 1-ms grid (the sensor latency in whole steps)
dispersions:
  perturbation.seed: {dist: seed}
  sensors.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.body_rates_dps: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.air_data_deg: {dist: uniform, low: -1.0, high: 1.0}
  disturbance.accel_dps2: {dist: direction}
criteria:
  - {metric: departed, max: 0}                 # no loss of control
  - {metric: all.attitude.peak, max: 8.0}      # max attitude error <= 8 deg
