"""The stack's Fast DDS profile: how it is chosen, that Fast DDS accepts it, that every process gets it."""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from smrac_ros.ros.dds_profile import PROFILE_ENV, DdsProfileError, lockstep_profile, use_dds_profile

REPO = Path(__file__).resolve().parents[2]
NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"

# a process that creates a participant, a node and a publisher: Fast DDS loads the profile then
_PARTICIPANT = ("import rclpy; from std_msgs.msg import Empty; rclpy.init(); n = rclpy.create_node('probe'); "
                "n.create_publisher(Empty, '/probe', 10); n.destroy_node(); rclpy.shutdown()")


def _fastdds_output(profile: str) -> str:
    env = dict(os.environ, **{name: profile for name in PROFILE_ENV})
    proc = subprocess.run([sys.executable, "-c", _PARTICIPANT], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout + proc.stderr


def test_default_is_the_shipped_profile_and_a_profile_already_set_is_kept(tmp_path):
    shipped = lockstep_profile()
    assert Path(shipped) == REPO / "config" / "fastdds_lockstep.xml"
    assert use_dds_profile() == str(Path(shipped).resolve())
    assert all(os.environ[name] == str(Path(shipped).resolve()) for name in PROFILE_ENV)
    own = tmp_path / "mine.xml"
    own.write_text("<profiles/>")
    os.environ[PROFILE_ENV[0]] = str(own)
    assert use_dds_profile() == str(own)                         # the user's wins over ours
    assert os.environ[PROFILE_ENV[0]] == str(own)
    assert use_dds_profile(str(own)) == str(own.resolve())       # explicit: both variables
    assert os.environ[PROFILE_ENV[1]] == str(own.resolve())
    assert use_dds_profile("none") is None
    assert all(os.environ[name] == "" for name in PROFILE_ENV)
    assert use_dds_profile() == ""                               # 'none' survives into child processes


def test_a_profile_fastdds_loads_from_the_working_directory_is_kept(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<profiles/>")
    assert use_dds_profile() == str((tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").resolve())
    assert not any(name in os.environ for name in PROFILE_ENV)     # Fast DDS finds it by itself


def test_a_missing_profile_is_refused_naming_the_option_and_the_value(tmp_path):
    with pytest.raises(DdsProfileError, match=r"--dds-profile: no such file: '.*nope\.xml'"):
        use_dds_profile(str(tmp_path / "nope.xml"))
    from smrac_ros.tools import run_all
    assert run_all.main(["--dds-profile", str(tmp_path / "nope.xml"), "--output", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_shipped_profile_is_a_default_writer_profile_with_a_nack_suppression_duration():
    root = ET.parse(lockstep_profile()).getroot()
    writers = root.findall(f"{NS}data_writer")
    assert [w.get("is_default_profile") for w in writers] == ["true"]
    duration = writers[0].find(f"{NS}times/{NS}nackSupressionDuration")
    seconds = int(duration.find(f"{NS}sec").text) + int(duration.find(f"{NS}nanosec").text) * 1e-9
    # longer than a lockstep step at any rate we run (>= 100 Hz), short against the 3 s heartbeat
    assert 0.01 <= seconds <= 0.1


def test_fastdds_loads_the_shipped_profile_without_an_error(tmp_path):
    assert "XMLPARSER" not in _fastdds_output(lockstep_profile())
    # control: the same check sees Fast DDS refuse a broken copy
    broken = tmp_path / "broken.xml"
    broken.write_text(Path(lockstep_profile()).read_text().replace("<sec>0</sec>", "<sec>zero</sec>"))
    assert "XMLPARSER" in _fastdds_output(str(broken))
