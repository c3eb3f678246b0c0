"""One run, one domain: domain leases, foreign-publisher detection, concurrent runs (faults: the DDS domain lease)."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import pytest

from smrac_ros.ros import domain
from smrac_ros.ros.domain import DomainInUse, lease_domain
from smrac_ros.tools import run_all
from smrac_ros.tools.mcap_run import iter_raw

# processes killed, signals, domains and /dev/shm: alone on the machine (scripts/test's serial phase)
pytestmark = pytest.mark.serial

REPO = Path(__file__).resolve().parents[2]
CONFIG = str(REPO / "config/paper_disturbed.yaml")


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    d = tmp_path / "locks"
    monkeypatch.setenv("SMRAC_LOCK_DIR", str(d))
    return d


def test_an_explicit_domain_held_by_another_run_is_refused_and_a_free_one_is_picked(lock_dir):
    first = lease_domain({"ROS_DOMAIN_ID": "42"})
    with pytest.raises(DomainInUse, match=rf"ROS_DOMAIN_ID=42: another smrac_ros run \(pid {os.getpid()}\)"):
        lease_domain({"ROS_DOMAIN_ID": "42"})
    env = {}
    picked = lease_domain(env)
    assert picked.chosen and env["ROS_DOMAIN_ID"] == str(picked.domain) and picked.domain != 42
    other = lease_domain({})
    assert other.domain not in (42, picked.domain)
    first.release()
    lease_domain({"ROS_DOMAIN_ID": "42"}).release()          # free again once released
    with pytest.raises(DomainInUse, match="ROS_DOMAIN_ID: expected a domain number, got 'x'"):
        lease_domain({"ROS_DOMAIN_ID": "x"})
    picked.release()
    other.release()


def test_smrac_domains_bounds_the_domains_a_run_picks(lock_dir):
    """SMRAC_DOMAINS (a site's share of the domains, or a test worker's) is where free domains come from."""
    env = {"SMRAC_DOMAINS": "60-61"}
    a, b = lease_domain(dict(env)), lease_domain(dict(env))
    assert {a.domain, b.domain} == {60, 61}
    with pytest.raises(DomainInUse, match=r"every DDS domain 60\.\.61 is held"):
        lease_domain(dict(env))
    with pytest.raises(DomainInUse, match="SMRAC_DOMAINS: expected 'lo-hi'"):
        lease_domain({"SMRAC_DOMAINS": "sixty"})
    a.release()
    b.release()


def test_a_lease_ends_with_its_process_however_it_ends(lock_dir):
    code = "from smrac_ros.ros.domain import lease_domain; import os; lease_domain({'ROS_DOMAIN_ID': '7'}); os._exit(9)"
    assert subprocess.run([sys.executable, "-c", code], env=dict(os.environ)).returncode == 9
    lease_domain({"ROS_DOMAIN_ID": "7"}).release()


class _Graph:
    """A stand-in node whose graph answers what each call to ``get_publishers_info_by_topic`` is given."""

    def __init__(self, *answers):
        self.answers = list(answers)

    def get_publishers_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=n, node_namespace="/") for n in self.answers.pop(0)]


def test_the_foreign_check_waits_for_a_publisher_s_node_name_then_names_it_or_says_it_has_none(monkeypatch):
    """Discovery can show an endpoint before its node's name: the report waits for the name (seen on a
    loaded machine: '_NODE_NAME_UNKNOWN_' in place of /stray_node), within a bound."""
    clock = iter([0.0, 1.0, 0.0, 11.0])
    monkeypatch.setattr(domain.time, "monotonic", lambda: next(clock))
    unknown = domain.UNKNOWN_NODE_NAME
    check = domain.ForeignPublishers(_Graph(["plant_node", unknown], ["plant_node", unknown],
                                            ["plant_node", "stray_node"]), name_wait_s=10.0)
    assert check.check(["/aircraft/state"]) is None
    assert check.check(["/aircraft/state"]) is None
    assert "(/plant_node, /stray_node)" in check.check(["/aircraft/state"])
    never = domain.ForeignPublishers(_Graph(["plant_node", unknown], ["plant_node", unknown]), name_wait_s=10.0)
    assert never.check(["/aircraft/state"]) is None
    assert "(/plant_node, a node discovery has not named)" in never.check(["/aircraft/state"])
    assert domain.ForeignPublishers(_Graph(["plant_node"])).check(["/aircraft/state"]) is None


STRAY = textwrap.dedent("""
    import sys, time, rclpy
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    node = rclpy.create_node("stray_node")
    node.create_publisher(Float64MultiArray, "/aircraft/state", 10)
    print("ready", flush=True)
    end = time.monotonic() + 600
    while time.monotonic() < end and sys.stdin.readline() == "":
        time.sleep(0.1)
""")


def test_a_stray_publisher_on_a_run_topic_stops_the_run_naming_topic_node_and_domain(tmp_path, lock_dir, capfd):
    stray = subprocess.Popen([sys.executable, "-c", STRAY], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert stray.stdout.readline().strip() == "ready"
        # An hour of sim time: only the one-publisher check can end this run, however long the
        # stray's discovery takes on a loaded machine (a short run could finish first and pass).
        code = run_all.main(["--config", CONFIG, "--output", str(tmp_path / "run"), "--in-process", "--no-report",
                             "-p", "scenario.duration:=3600.0"])
    finally:
        stray.stdin.write("quit\n")
        stray.stdin.flush()
        stray.wait(timeout=30)
    err = capfd.readouterr().err
    assert code == 1
    domain = os.environ["ROS_DOMAIN_ID"]
    assert "foreign traffic: /aircraft/state has 2 publishers" in err
    assert "/stray_node" in err and "/plant_node" in err and f"ROS_DOMAIN_ID={domain}" in err
    assert list(iter_raw(tmp_path / "run" / "run.mcap")) is not None        # the recording is still readable


def _start_run_all(out, env, duration="2.0", *extra):
    return subprocess.Popen([sys.executable, "-m", "smrac_ros.tools.run_all", "--config", CONFIG, "--output", str(out),
                             "--no-report", "-p", f"scenario.duration:={duration}", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)


# A run held in discovery until the test ends it: the managed controller waits, unconfigured, for a
# lifecycle manager that never comes, and the plant's start-up watchdog waits an hour for it.
HELD_IN_DISCOVERY = ("-p", "controller.managed:=true", "-p", "ros.startup_timeout_s:=3600.0")


def test_a_second_run_on_the_same_explicit_domain_is_refused_clearly(tmp_path, lock_dir):
    env = dict(os.environ)
    first = _start_run_all(tmp_path / "a", env, "4.0", *HELD_IN_DISCOVERY)
    try:
        line = first.stdout.readline()
        while line and "DDS domain" not in line:
            line = first.stdout.readline()
        assert f"DDS domain {env['ROS_DOMAIN_ID']} (ROS_DOMAIN_ID)" in line
        second = subprocess.run([sys.executable, "-m", "smrac_ros.tools.run_all", "--config", CONFIG,
                                 "--output", str(tmp_path / "b")], capture_output=True, text=True, env=env,
                                timeout=300, cwd=REPO)
        assert second.returncode == 2
        assert (f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}: another smrac_ros run (pid {first.pid}) is using this domain"
                in second.stderr)
        assert not (tmp_path / "b").exists()
        assert first.poll() is None                       # the first run was there all along
    finally:
        first.send_signal(signal.SIGINT)
        out, err = first.communicate(timeout=240)
    assert first.returncode == 130, err


def test_two_runs_on_default_domains_both_succeed_bit_identical_to_a_solo_run(tmp_path, lock_dir):
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    solo = _start_run_all(tmp_path / "solo", env)
    assert solo.wait(timeout=240) == 0, solo.stderr.read()
    runs = [_start_run_all(tmp_path / name, env) for name in ("a", "b")]
    domains = []
    for p in runs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        domains.append(next(ln for ln in out.splitlines() if "DDS domain" in ln))
    assert domains[0] != domains[1] and all("free domain picked" in d for d in domains)
    reference = sorted(iter_raw(tmp_path / "solo" / "run.mcap"))
    assert len(reference) > 0
    for name in ("a", "b"):
        assert sorted(iter_raw(tmp_path / name / "run.mcap")) == reference
