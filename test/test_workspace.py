"""The ROS-workspace path: colcon builds the package, and the installed executables run a scenario."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ("plant_node", "reference_node", "controller_node", "run_all", "simulate", "replay", "report")


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    colcon = Path(sys.executable).with_name("colcon")
    if not colcon.exists():
        colcon = shutil.which("colcon")
    assert colcon, "colcon is a test dependency (requirements.txt)"
    ws = tmp_path_factory.mktemp("ws")
    proc = subprocess.run([str(colcon), "build", "--base-paths", str(REPO), "--build-base", str(ws / "build"),
                           "--install-base", str(ws / "install")], cwd=ws, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return ws / "install"


def test_colcon_install_has_the_ament_layout(install):
    pkg = install / "smrac_ros"
    for exe in EXECUTABLES:
        path = pkg / "lib" / "smrac_ros" / exe
        assert path.is_file() and os.access(path, os.X_OK), exe
    assert (pkg / "share" / "ament_index" / "resource_index" / "packages" / "smrac_ros").is_file()
    assert (pkg / "share" / "smrac_ros" / "package.xml").is_file()
    shipped = {p.name for p in (REPO / "config").glob("*.yaml")} | {"fastdds_lockstep.xml", "foxglove_layout.json"}
    assert {p.name for p in (pkg / "share" / "smrac_ros" / "config").glob("*.*")} == shipped
    assert (pkg / "lib" / "python3.11" / "site-packages" / "smrac_ros" / "aircraft" / "sets.yaml").is_file()


def _in_workspace(install, cmd, cwd, timeout=240):
    """Run ``cmd`` in a shell that sourced the install's setup.sh (what a ROS user does)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run(["bash", "-c", f". '{install}/setup.sh' && {cmd}"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_installed_executables_run_a_short_scenario(install, tmp_path):
    lib = install / "smrac_ros" / "lib" / "smrac_ros"
    where = _in_workspace(install, "python3 -c 'import smrac_ros; print(smrac_ros.__file__)'", tmp_path)
    assert where.stdout.strip().startswith(str(install)), where.stdout + where.stderr
    # run_all from the install, its default config from share/, its nodes from lib/smrac_ros
    out = tmp_path / "run"
    proc = _in_workspace(install, f"'{lib}/run_all' --output '{out}' -p scenario.duration:=0.5", tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for node in ("plant_node", "reference_node", "controller_node"):
        assert f"started {node} (pid" in proc.stdout and f"from {lib / node}," in proc.stdout, node
    # the Fast DDS profile from share/ too
    profile = install / "smrac_ros" / "share" / "smrac_ros" / "config" / "fastdds_lockstep.xml"
    assert f"Fast DDS profile: {profile.resolve()}" in proc.stdout
    for name in ("run.mcap", "summary.json", "metrics.md", "controls.png"):
        assert (out / name).is_file(), name
    # the installed node refuses a bad parameter like the source one
    bad = _in_workspace(install, f"'{lib}/controller_node' --ros-args -p controller.lam:=-2.0", tmp_path, 60)
    assert bad.returncode == 2 and "controller.lam" in bad.stderr
