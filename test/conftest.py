"""Every test gets its own DDS domain, localhost discovery, a log directory, and no Fast DDS profile
left by an earlier test (run_all in-process sets one in this process's environment)."""

import itertools
import os

import pytest

from smrac_ros.ros.dds_profile import PROFILE_ENV

_domain = itertools.count(10 + os.getpid() % 50)


@pytest.fixture(autouse=True)
def isolated_dds(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(next(_domain) % 101 + 1))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    monkeypatch.setenv("HOME", os.environ.get("HOME", str(tmp_path)))
    for name in PROFILE_ENV:
        # set, then removed: monkeypatch then restores the variable's state from before the test
        monkeypatch.setenv(name, os.environ.get(name, ""))
        monkeypatch.delenv(name)
    yield
