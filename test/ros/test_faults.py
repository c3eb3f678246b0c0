"""Faults: a node killed mid-run, Ctrl-C to run_all, malformed traffic on every subscribed topic."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy

from smrac_ros.ros.conversions import labelled_array, vector3_stamped
from support.topics import REFERENCE_LAYOUT, STATE_LAYOUT
from smrac_ros.ros.lockstep import LOCKSTEP_QOS
from smrac_ros.ros.shm import fastdds_files, mapped_by, stale_files
from smrac_ros.scenario import Scenario
from smrac_ros.systems import run_sampled
from smrac_ros.tools.mcap_run import check_recording, read_topics, record_from_mcap, run_end
from support.campaigns import wait_for

# processes killed, signals, domains and /dev/shm: alone on the machine (scripts/test's serial phase)
pytestmark = pytest.mark.serial

REPO = Path(__file__).resolve().parents[2]
# An hour: no watchdog can end these runs, so whatever stops one is what the test did to it (a killed
# node's exit, seen by run_all; Ctrl-C), however slow a loaded machine makes the rest.
WATCHDOG_S = 3600.0


def _start_run_all(out, duration=120.0):
    """run_all in separate processes; returns (process, {node: pid}) once it is stepping."""
    proc = subprocess.Popen([sys.executable, "-m", "smrac_ros.tools.run_all", "--config",
                             str(REPO / "config/paper_disturbed.yaml"), "--output", str(out), "--no-report",
                             "-p", f"scenario.duration:={duration}", "-p", f"ros.watchdog_s:={WATCHDOG_S}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    pids = {}
    deadline = time.monotonic() + 600
    for line in proc.stdout:
        m = re.match(r"run_all: started (\w+) \(pid (\d+)", line)
        if m:
            pids[m.group(1)] = int(m.group(2))
        m = re.match(r"run_all: sim +([\d.]+) /", line)
        if m and float(m.group(1)) > 0.5:
            return proc, pids
        assert time.monotonic() < deadline, "run_all did not start stepping"
    raise AssertionError(f"run_all ended early: {proc.wait()} {proc.stderr.read()}")


def _no_stale_files_of(before, ours):
    """None of this run's Fast DDS files is left unused. A port file can be shared with another DDS
    job's participants (seen beside other runs): unmapped for a moment while one of them opens or
    closes it, it is not a leftover unless it stays so (that job maps or removes it)."""
    stale = []

    def none_left():
        stale[:] = stale_files(before, ours)
        return not stale
    try:
        wait_for(none_left, 60, "the run's Fast DDS files to be mapped by a live process or removed")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: left {stale}") from None


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purposes; /proc tells
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().split()[2] != "Z"


def _assert_readable_up_to_last_step(mcap):
    check_recording(mcap)
    sc = Scenario.from_yaml(mcap.parent / "scenario.yaml")
    rec = record_from_mcap(mcap, sc)
    n = rec.t.size
    assert n > 10
    np.testing.assert_array_equal(np.round(rec.t / (sc.dt_ns * 1e-9)), np.arange(n))   # no gap
    sim = run_sampled(Scenario.from_flat(sc.values, {"scenario.duration": (n - 1) * sc.dt_ns * 1e-9}))
    np.testing.assert_allclose(rec.x, sim.x[:n], rtol=0, atol=1e-9)
    return n


@pytest.mark.parametrize("victim", ["plant_node", "reference_node", "controller_node"])
def test_sigkill_of_a_node_stops_the_run_names_it_and_keeps_the_recording(tmp_path, victim):
    shm_before = fastdds_files()
    out = tmp_path / "run"
    proc, pids = _start_run_all(out)
    ours = mapped_by([proc.pid, *pids.values()])            # this run's files (another run's are not)
    assert ours
    os.kill(pids[victim], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode not in (0, None)
    # named by its exit (status -9), which run_all sees at once: no watchdog could have fired
    assert any(victim in ln and "status -9" in ln for ln in err.splitlines()), err
    assert not any(_alive(pid) for pid in pids.values())
    _assert_readable_up_to_last_step(out / "run.mcap")
    _no_stale_files_of(shm_before, ours)          # the killed node's segments were cleaned


def test_ctrl_c_to_run_all_stops_everything_finalizes_the_recording_and_exits_130(tmp_path):
    shm_before = fastdds_files()
    out = tmp_path / "run"
    proc, pids = _start_run_all(out)
    ours = mapped_by([proc.pid, *pids.values()])            # this run's files (another run's are not)
    assert ours
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert not any(_alive(pid) for pid in pids.values())
    n = _assert_readable_up_to_last_step(out / "run.mcap")
    assert n < 120 * 100                                  # it really was interrupted mid-run
    _no_stale_files_of(shm_before, ours)          # no Fast DDS shared-memory file of ours left
    info = json.loads((out / "run.json").read_text())
    assert info["phase"] == "stepping" and info["exit_status"] == 130
    end = run_end(out / "run.mcap")
    assert end["phase"] == "stepping" and 10 < int(end["steps_recorded"]) <= n


def test_a_step_is_on_file_only_when_every_topic_has_it_whatever_order_its_messages_come_in(tmp_path):
    """A step's messages come from three writers in no fixed order. The recorder counts a step (and
    a run complete) only when every topic has it: an interrupted run's end record then never claims
    a step whose truth or estimates did not arrive (seen: the state and diagnostics of the last step
    on file, its truth not)."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray
    from smrac_ros.ros.recorder import RecorderNode
    from support.topics import topics_of

    sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml", {"scenario.duration": 0.03})
    topics = topics_of(sc).table()
    steps = sc.steps

    def message(type_name, t_ns):
        if type_name.endswith("Clock"):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        elif type_name.endswith("Vector3Stamped"):
            msg = vector3_stamped(t_ns, "frame", [0.0, 0.0, 0.0])
        else:
            msg = Float64MultiArray(data=[float(t_ns), 0.0])
        return serialize_message(msg)

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        recorder = RecorderNode(tmp_path / "run.mcap", steps, {"scenario": sc.to_ros_yaml()}, topics,
                                dt_ns=sc.dt_ns, context=ctx)
        completions = []
        recorder.on_change = lambda: completions.append(recorder.steps_recorded)
        deliver = {sub.topic_name: sub.callback for sub in recorder._subs}
        late = next(t for t in topics if t.endswith("/truth"))
        for k in range(steps + 1):
            for topic, type_name in reversed(list(topics.items())):        # the controller's first
                if not (topic == late and k == steps):
                    deliver[topic](message(type_name, k * sc.dt_ns))
        assert recorder.steps_recorded == steps and not recorder.complete and recorder.phase == "stepping"
        assert completions == []
        deliver[late](message(topics[late], steps * sc.dt_ns))
        assert recorder.steps_recorded == steps + 1 and recorder.complete and completions == [steps + 1]
        recorder.close()
        recorder.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_ctrl_c_during_discovery_exits_130_with_a_valid_recording_that_report_calls_interrupted(tmp_path):
    """Held in discovery (a managed controller nobody configures), then Ctrl-C: nothing was stepped."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "smrac_ros.tools.run_all", "--config",
                             str(REPO / "config/paper_disturbed.yaml"), "--output", str(out), "--no-report",
                             "-p", "controller.managed:=true", "-p", "ros.startup_timeout_s:=3600.0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    for line in proc.stdout:
        if "waiting for the nodes (discovery" in line:
            break
    else:
        raise AssertionError(f"run_all ended early: {proc.wait()} {proc.stderr.read()}")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted before the first step" in err
    assert check_recording(out / "run.mcap")                      # finalized: summary, channels
    assert json.loads((out / "run.json").read_text())["phase"] == "discovery"
    assert run_end(out / "run.mcap") == {"phase": "discovery", "exit_status": "130", "steps_recorded": "0",
                                         "steps": str(Scenario.from_yaml(out / "scenario.yaml").steps + 1)}
    rep = subprocess.run([sys.executable, "-m", "smrac_ros.tools.report", str(out / "run.mcap")],
                         capture_output=True, text=True, cwd=REPO, timeout=300)
    assert rep.returncode == 2
    assert "interrupted before the first step" in rep.stderr and "no messages on" not in rep.stderr


class _Saboteur:
    """Publishes malformed traffic on every topic the nodes subscribe to, at every /clock tick."""

    def __init__(self, ctx):
        from geometry_msgs.msg import Vector3Stamped
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray
        self.node = rclpy.create_node("saboteur", context=ctx)
        q = LOCKSTEP_QOS
        self.state = self.node.create_publisher(Float64MultiArray, "/aircraft/state", q)
        self.ref = self.node.create_publisher(Float64MultiArray, "/reference/state", q)
        self.surf = self.node.create_publisher(Vector3Stamped, "/controller/surfaces", q)
        self.node.create_subscription(Clock, "/clock", self._on_clock, q)
        self.dt_ns = 10_000_000
        self.sent = 0

    def _on_clock(self, msg):
        t = msg.clock.sec * 10**9 + msg.clock.nanosec
        k = t // self.dt_ns
        if k % 7 != 3:
            return
        n_state, n_ref = len(STATE_LAYOUT) - 1, len(REFERENCE_LAYOUT) - 1
        bad = [labelled_array(STATE_LAYOUT, t, [0.0] * (n_state - 2)),                 # wrong length
               labelled_array(STATE_LAYOUT, t, [float("nan")] + [0.0] * (n_state - 1)),  # NaN
               labelled_array(STATE_LAYOUT, t - self.dt_ns, [0.0] * n_state),           # stale / duplicate
               labelled_array(STATE_LAYOUT, t + 50 * self.dt_ns, [0.0] * n_state)]      # from the future
        for m in bad:
            self.state.publish(m)
        self.ref.publish(labelled_array(REFERENCE_LAYOUT, t, [float("inf")] * n_ref))
        self.ref.publish(labelled_array(REFERENCE_LAYOUT, t - self.dt_ns, [0.0] * n_ref))
        self.surf.publish(vector3_stamped(t, "surfaces", [float("nan"), 0.0, 0.0]))
        self.surf.publish(vector3_stamped(t + 3 * self.dt_ns, "surfaces", [0.0, 0.0, 0.0]))
        self.sent += 8


def test_malformed_traffic_is_refused_and_the_run_stays_correct(tmp_path, capfd, monkeypatch):
    """Wrong length, NaN/Inf, stale, duplicate and future stamps on /aircraft/state,
    /reference/state and /controller/surfaces: each refused with a log line naming topic and
    reason; the controller's commands and estimates equal the clean run's."""
    from smrac_ros.nodes.controller_node import ControllerNode
    from smrac_ros.nodes.plant_node import PlantNode
    from smrac_ros.nodes.reference_node import ReferenceNode
    from smrac_ros.ros.lockstep import make_executor, scenario_overrides, spin_until_finished
    from smrac_ros.ros.recorder import RecorderNode
    from support.topics import topics_of
    from smrac_ros.ros import lockstep
    # the saboteur is a second publisher on purpose: the one-publisher check (its own test, in
    # test_foreign_traffic) would end this run whenever it lasts past its first 0.5-s look (seen in CI)
    monkeypatch.setattr(lockstep, "FOREIGN_CHECK_S", 3600.0)

    sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml", {"scenario.duration": 1.0,
                                                                   "ros.expected_recorders": 1})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    mcap = tmp_path / "run.mcap"
    try:
        ov = scenario_overrides(sc)
        t = topics_of(sc)
        recorder = RecorderNode(mcap, sc.steps, {"scenario": sc.to_ros_yaml()}, t.table(), context=ctx)
        saboteur = _Saboteur(ctx)
        nodes = [ReferenceNode(parameter_overrides=ov, context=ctx), ControllerNode(parameter_overrides=ov, context=ctx),
                 PlantNode(parameter_overrides=ov, context=ctx)]
        ex = make_executor(context=ctx)
        for n in [recorder, saboteur.node, *nodes]:
            ex.add_node(n)
        assert spin_until_finished(ex, nodes) is None
        recorder.close()
        for n in [recorder, saboteur.node, *nodes]:
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert saboteur.sent > 0
    logs = capfd.readouterr().err
    for topic, reason in [("/aircraft/state", "expected 12 elements"), ("/aircraft/state", "non-finite"),
                          ("/aircraft/state", "stale or duplicate"), ("/aircraft/state", "from the future"),
                          ("/reference/state", "non-finite"), ("/reference/state", "stale or duplicate"),
                          ("/controller/surfaces", "non-finite"), ("/controller/surfaces", "refused")]:
        assert any(topic in ln and reason in ln for ln in logs.splitlines()), (topic, reason)
    # the recording holds the saboteur's messages too: keep what the real nodes published (the
    # garbage is malformed, non-finite or all-zero; no real message is all-zero)
    def real(msgs, width):
        vals = [np.asarray(m.data[1:]) if hasattr(m, "data") else np.array([m.vector.x, m.vector.y, m.vector.z])
                for _, m in msgs]
        return np.array([v for v in vals if v.size == width and np.all(np.isfinite(v)) and np.any(v != 0.0)])
    sim = run_sampled(sc)
    topics = read_topics(mcap)
    u = real(topics["/controller/surfaces"], 3)
    x = real(topics["/aircraft/state"], len(STATE_LAYOUT) - 1)
    est = real(topics["/controller/estimates"], 39)
    assert len(u) == len(x) == len(est) == sc.steps + 1
    np.testing.assert_array_equal(u, sim.u)                        # commands from clean inputs only
    np.testing.assert_array_equal(x[:, :8], sim.state)             # the plant refused the bad commands
    np.testing.assert_array_equal(est[:, :30].reshape(-1, 3, 10), sim.A_hat)   # estimates never fed garbage
