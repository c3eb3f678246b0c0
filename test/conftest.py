"""Every test gets its own DDS domain, localhost discovery, a log directory, and no Fast DDS profile
left by an earlier test (run_all in-process sets one in this process's environment).

Under pytest-xdist (``scripts/test`` runs one worker a core) each worker takes its own share of the
domains 1..101, for the domain each test sets and for those run_all picks when a test leaves
ROS_DOMAIN_ID unset (``SMRAC_DOMAINS``): two workers never meet on one domain.
"""

import itertools
import os

import pytest

from smrac_ros.ros.dds_profile import PROFILE_ENV
from smrac_ros.ros.domain import DOMAINS, DOMAINS_ENV


def _worker_domains() -> range:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")          # gw0, gw1, ... (absent: one process)
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    if not worker.startswith("gw") or count <= 1:
        return DOMAINS
    share = len(DOMAINS) // count
    lo = DOMAINS.start + int(worker[2:]) * share
    return range(lo, lo + share)


WORKER_DOMAINS = _worker_domains()
_domain = itertools.count(os.getpid() % len(WORKER_DOMAINS))


def next_domain() -> int:
    """A domain of this worker's share no earlier test of it used last (cycling)."""
    return WORKER_DOMAINS[next(_domain) % len(WORKER_DOMAINS)]


@pytest.fixture(autouse=True)
def isolated_dds(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(next_domain()))
    monkeypatch.setenv(DOMAINS_ENV, f"{WORKER_DOMAINS.start}-{WORKER_DOMAINS.stop - 1}")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    monkeypatch.setenv("HOME", os.environ.get("HOME", str(tmp_path)))
    for name in PROFILE_ENV:
        # set, then removed: monkeypatch then restores the variable's state from before the test
        monkeypatch.setenv(name, os.environ.get(name, ""))
        monkeypatch.delenv(name)
    yield
