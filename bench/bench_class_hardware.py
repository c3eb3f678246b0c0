"""What the class's actuators, sensors and faults cost a run of the systems that fly behind them.

Each case is the spacecraft on our RK4 hub (`spacecraft_disturbed.yaml`, structured backend) and the
test folder's point mass, flown bare and with the hardware, measured side by side in this run; the
ratio is the run's wall time over the bare one's. A lagged actuator flies the plant in
`scenario.plant_substeps` pieces a period, so it costs about that many plant steps.

    python bench/bench_class_hardware.py
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))      # the point mass plug-in

from smrac_ros.scenario import Scenario, shipped_config  # noqa: E402
from smrac_ros.systems import run_sampled  # noqa: E402

CASES = {
    "bare": {},
    "limits + delay": {"actuators.max": [0.8], "actuators.min": [-0.8], "actuators.rate": [2.0],
                       "actuators.delay_steps": 2},
    "lag (w = 5 rad/s)": {"actuators.bandwidth_rad_s": 5.0},
    "sensors": {"sensors.noise_omega": [1e-4], "sensors.bias_sigma": [1e-3], "sensors.latency_steps": 1},
    "faults": {"faults.time_s": 5.0, "faults.effectiveness": [0.5, 1.0, 1.0], "faults.parameters_fraction": 0.2},
}
SYSTEMS = {
    "spacecraft": (lambda ov: Scenario.from_yaml(shipped_config("spacecraft_disturbed.yaml"),
                                                 dict({"plant.backend": "structured", "scenario.duration": 60.0}, **ov))),
    "pointmass": (lambda ov: Scenario.from_flat(dict(
        {"system.name": "pointmass", "system.module": "support.pointmass_system:pointmass",
         "scenario.duration": 60.0, "scenario.control_rate_hz": 50.0, "scenario.plant_substeps": 2,
         "controller.Am_diag": [-1.0] * 3, "controller.lam": 1.0, "controller.Gamma1_diag": [1.0] * 3,
         "controller.Gamma2_diag": [0.01] * 3}, **ov))),
}


def best_of(sc, repeats=3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_sampled(sc)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    for name, scenario in SYSTEMS.items():
        bare = None
        for case, overrides in CASES.items():
            sc = scenario(overrides)
            t = best_of(sc)
            bare = bare or t
            print(f"{name:11s} {case:18s} {sc.steps:6d} steps  {1e6 * t / sc.steps:7.1f} us/step  x{t / bare:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
