"""What the controller measures of the airplane: the class's sensors under the airplane's degree-named keys.

The airplane's measurement is the class's (``smrac_ros.systems.sensors.ClassSensors``) on its 11
channels in the class's order, sigma, omega, eta and the input: phi, theta, psi, p, q, r, alpha, beta
and the aileron, rudder and elevator positions. Its keys name the same groups in degrees:
``sensors.noise_attitude_deg`` (sigma), ``noise_rates_dps`` (omega), ``noise_air_data_deg`` (eta),
``noise_surfaces_deg`` (the input), the biases of the first three (the surface sensors have none),
``sensors.latency_steps`` and ``sensors.seed``. A batch of airplanes measures through the class's
``batch_hardware.SensorRows``, draw for draw the same.
"""

from __future__ import annotations

import numpy as np

from smrac_ros.systems.sensors import ClassSensors

# the class's group of each of the airplane's degree-named keys (noise, bias)
GROUPS = {"sigma": ("sensors.noise_attitude_deg", "sensors.bias_attitude_deg"),
          "omega": ("sensors.noise_rates_dps", "sensors.bias_rates_dps"),
          "eta": ("sensors.noise_air_data_deg", "sensors.bias_air_data_deg"),
          "input": ("sensors.noise_surfaces_deg", None)}


def sensors_of(sc) -> ClassSensors:
    """The airplane's sensors of scenario ``sc`` (ideal, the truth itself, when every key is at 0).

    Parameters
    ----------
    sc : Scenario
        Its ``sensors.*`` keys, in deg and deg/s.
    """
    noise = {g: float(np.radians(sc[n])) for g, (n, _) in GROUPS.items()}
    bias = {g: np.radians(np.asarray(sc[b], dtype=float)) for g, (_, b) in GROUPS.items() if b is not None}
    return ClassSensors(3, 2, 3, noise, bias, int(sc["sensors.latency_steps"]), int(sc["sensors.seed"]))
