# The spacecraft on Basilisk's hub (spacecraft_disturbed.yaml: 30 % inertia error with products of inertia,
# Basilisk's example disturbance 0.25 / -0.25 / 0.1 N m, a 1 N m torquer) as a campaign: the true inertia
# (perturbation.seed), the initial attitude error (a rotation vector of up to 10 deg a component), the initial
# rate error and the disturbance's direction (its size kept) dispersed. The run is cut to 300 s: the slew
# (10-130 s), then 100 s of tracking the rotating frame (from 200 s), the last 10 s the final error.
#   scripts/campaign --config config/campaign_spacecraft.yaml                       # SMRAC alone
#   scripts/campaign --config config/campaign_spacecraft.yaml --compare smrac,mrp_feedback
#   scripts/campaign --config config/campaign_spacecraft.yaml -p plant.backend:=structured --runs 200 \
#       --compare smrac,indi,l1,dynamic_inversion,incremental_smrac,adaptive_indi,rls_indi   # with margins, on our hub
# The baselines fly with the gains bench/tune_spacecraft.py picked on seeds 1000-1009 (never a member's
# draw here: perturbation.seed takes 31-bit draws of this master seed, member 0 the base's seed 1).
campaign:
  name: spacecraft
  base: spacecraft_disturbed.yaml
  overrides:
    scenario.duration: 300.0
    controller.mrp_K: 36.0            # mrpFeedback, tuned (spacecraft_mrp_feedback.yaml)
    controller.mrp_P: 180.0
    controller.mrp_Ki: 0.0001
    controller.mrp_K1: 0.4            # mrpSteering + rateServoFullNonlinear, tuned (spacecraft_mrp_steering.yaml)
    controller.servo_P: 1440.0
    controller.servo_Ki: 100.0
    controller.servo_integral_limit: 1000.0
  runs: 1000
  master_seed: 20261218
  sampler: random
  rank_by: track_rms_deg
  worst_k: 3
dispersions:
  perturbation.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -10.0, high: 10.0}
  initial_errors.body_rates_dps: {dist: uniform, low: -0.2, high: 0.2}
  spacecraft.disturbance_nm: {dist: direction}
criteria:
  - {metric: departed, max: 0}                  # in control (attitude error below 45 deg throughout)
  - {metric: final_error_deg, max: 0.05}        # the spacecraft's target: final error within 0.05 deg
  - {metric: peak_torque_nm, max: 1.0}          # within the torquer's limit
