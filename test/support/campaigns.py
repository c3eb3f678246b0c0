"""Small campaigns for the tests: short runs of the paper's disturbed case, every sampler feature used."""

import subprocess
import sys
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

DISPERSIONS = """\
dispersions:
  perturbation.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
  initial_errors.air_data_deg[0]: {dist: normal, mean: 0.0, std: 0.5}
  disturbance.accel_dps2: {dist: direction}
  actuators.delay_steps: {dist: choice, values: [0, 1]}
"""


def campaign_yaml(tmp_path, runs=12, duration=3.0, sampler="random", chunk_size=0, extra="", dispersions=DISPERSIONS,
                  criteria="  - {metric: departed, max: 0}\n  - {metric: all.attitude.peak, max: 4.5}\n", name="t"):
    """Write a campaign file; returns its path."""
    text = textwrap.dedent(f"""\
        campaign:
          name: {name}
          base: paper_disturbed.yaml
          overrides: {{scenario.duration: {duration}}}
          runs: {runs}
          master_seed: 7
          sampler: {sampler}
          chunk_size: {chunk_size}
          worst_k: 2
          tdm_max_extra_steps: 12
        """) + extra + dispersions + "criteria:\n" + criteria
    path = Path(tmp_path) / f"{name}_{sampler}_{runs}.yaml"
    path.write_text(text)
    return path


def campaign_cmd(*args):
    """The campaign command as a user runs it (the module, in this interpreter)."""
    return [sys.executable, "-m", "smrac_ros.tools.campaign", "--no-progress", *map(str, args)]


def wait_for(predicate, timeout, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def run(cmd, timeout=300, **kw):
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout, **kw)
