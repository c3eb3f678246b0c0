# Sensor preset: a low-cost MEMS autopilot (a Pixhawk-class board), layered over a scenario:
#   scripts/run_all --config config/paper_disturbed_actuators.yaml --params-file config/sensors_mems.yaml
# White noise is rms per 10-ms sample (100 Hz). Figures and where they come from:
# - rates: InvenSense MPU-6000 product specification (PS-MPU-6000A-00, rev. 3.4), total rms gyro noise
#   0.05 deg/s with its 100-Hz low-pass; doubled here to 0.1 deg/s for airframe vibration (our
#   assumption). Its zero-rate output is +-20 deg/s before calibration; we take 0.2 deg/s left after
#   the autopilot's in-flight bias estimation (assumption).
# - attitude: an EKF attitude from that IMU, 0.1 deg rms noise, 0.5 deg roll/pitch and 2 deg heading
#   bias (magnetometer), typical of such autopilots' stated accuracy.
# - air data: small alpha/beta vanes or a multi-hole probe, 0.5 deg rms, 1 deg of alignment bias.
# - surfaces: hobby-servo potentiometer feedback, 0.2 deg rms.
# - latency: two control periods (20 ms: sensor filtering and the autopilot's estimator).
/**:
  ros__parameters:
    sensors:
      noise_attitude_deg: 0.1
      noise_rates_dps: 0.1
      noise_air_data_deg: 0.5
      noise_surfaces_deg: 0.2
      bias_attitude_deg: [0.5, -0.5, 2.0]
      bias_rates_dps: [0.2, -0.2, 0.2]
      bias_air_data_deg: [1.0, -1.0]
      latency_steps: 2
