# The paper's robustness claim as a campaign: its disturbed case (30 % derivative error, initial-condition
# errors, a 6 deg/s^2 disturbance on each axis; paper_disturbed.yaml) with the perturbation seed, the
# initial-condition errors (within the paper's magnitudes, either sign) and the disturbance direction
# (the paper's |d| = 6 sqrt(3) deg/s^2, pointing anywhere) dispersed. `scripts/campaign` runs it.
campaign:
  name: paper
  base: paper_disturbed.yaml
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
