"""Every test gets its own DDS domain, localhost discovery and a log directory."""

import itertools
import os

import pytest

_domain = itertools.count(10 + os.getpid() % 50)


@pytest.fixture(autouse=True)
def isolated_dds(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(next(_domain) % 101 + 1))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    monkeypatch.setenv("HOME", os.environ.get("HOME", str(tmp_path)))
    yield
