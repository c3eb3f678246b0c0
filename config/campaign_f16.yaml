# The paper's dispersions on JSBSim's F-16, flown by the paper's law (f16_smrac.yaml; the shipped law,
# f16_disturbed.yaml, is flown beside INDI and L1 by compare_f16.yaml): the identified model with a 30 % error
# drawn by the seed, the F-16's actuators, hedge + box, against the F-16's targets (manual: JSBSim's F-16). Run it as is (the
# paper's regressor) and with -p controller.pitch_terms:=bias_hinges to compare the two on the same
# members. JSBSim's instances step one by one under the batched law (about 0.4 s a member once its reference is cached), so 200 members take minutes, not seconds.
campaign:
  name: f16
  base: f16_smrac.yaml
  runs: 200
  master_seed: 20261216
  sampler: random
  rank_by: all.attitude.peak
  worst_k: 3
  tdm_max_extra_steps: 40
dispersions:
  perturbation.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.body_rates_dps: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.air_data_deg: {dist: uniform, low: -1.0, high: 1.0}
  disturbance.accel_dps2: {dist: direction}
criteria:
  - {metric: departed, max: 0}                 # no loss of control
  - {metric: all.attitude.peak, max: 8.0}      # max attitude error <= 8 deg
