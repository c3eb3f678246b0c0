# Sensor preset: a flight-grade inertial reference and air-data system, layered over a scenario:
#   scripts/run_all --config config/paper_disturbed_actuators.yaml --params-file config/sensors_flight_grade.yaml
# (ROS: a second --params-file; a campaign: campaign.base: [paper_disturbed_actuators.yaml, sensors_flight_grade.yaml]).
# White noise is rms per 10-ms sample (100 Hz). Figures and where they come from:
# - rates: a navigation-grade ring-laser/fibre-optic IMU (Honeywell HG1700-class, angle random walk
#   about 0.125 deg/sqrt(h), bias stability about 1 deg/h). 0.125 deg/sqrt(h) = 0.0021 deg/sqrt(s), so
#   0.02 deg/s rms per 100-Hz sample; the 1 deg/h bias (0.0003 deg/s) is negligible over a 20-s turn.
# - attitude: the INS solution of such a unit, 0.05 deg accuracy (our bias, a different sign per axis),
#   heading 0.1 deg, and about 0.01 deg rms of sample-to-sample noise.
# - air data: alpha/beta vanes of an air-data computer, 0.1 deg rms (resolution and local flow),
#   0.2 deg of alignment bias.
# - surfaces: LVDT/RVDT position feedback of a fly-by-wire actuator, 0.05 deg rms.
# - latency: one control period (10 ms) from the sensors to the flight computer.
# These are typical published class figures, not one data sheet's; set your own sensors' numbers here.
/**:
  ros__parameters:
    sensors:
      noise_attitude_deg: 0.01
      noise_rates_dps: 0.02
      noise_air_data_deg: 0.1
      noise_surfaces_deg: 0.05
      bias_attitude_deg: [0.05, -0.05, 0.1]
      bias_rates_dps: [0.0003, -0.0003, 0.0003]
      bias_air_data_deg: [0.2, -0.2]
      latency_steps: 1
