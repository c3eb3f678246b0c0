# campaign_paper.yaml over the case with the F-16's actuators, flown by the paper's law (smrac_actuators.yaml: a
# 20.2 rad/s lag and rate limits, with pseudo-control hedging and the +-50 % projection box): the same
# dispersions of the perturbation seed, the initial-condition errors and the disturbance direction. The shipped
# law (paper_disturbed_actuators.yaml, the incremental SMRAC) is flown on 1,000 members beside INDI and L1 by
# compare_actuators.yaml; fly it over these 10,000 members with -p controller.law:=incremental_smrac (its
# other keys are the defaults).
campaign:
  name: actuators
  base: smrac_actuators.yaml
  runs: 10000
  master_seed: 20261216
  sampler: random
  rank_by: all.attitude.peak
  worst_k: 5
  tdm_max_extra_steps: 40          # --time-delay-margin searches 0 .. 400 ms of extra input delay
dispersions:
  perturbation.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.body_rates_dps: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.air_data_deg: {dist: uniform, low: -1.0, high: 1.0}
  disturbance.accel_dps2: {dist: direction}
criteria:
  - {metric: departed, max: 0}                 # no loss of control
  - {metric: all.attitude.peak, max: 8.0}      # max attitude error <= 8 deg
