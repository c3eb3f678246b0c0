"""Replay (watching a run, re-running a controller against it) and offline reports."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from smrac_ros.aircraft import system as airframe
from smrac_ros.ros.lockstep import make_executor
from smrac_ros.ros.recorder import _message_class
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.build import build
from smrac_ros.systems import run_sampled
from smrac_ros.tools import run_all
from smrac_ros.tools.mcap_run import read_topics
from smrac_ros.aircraft.report import metrics, phases

from conftest import next_domain

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A short recorded run of paper_disturbed (in-process stack, its own DDS domain)."""
    out = tmp_path_factory.mktemp("rec") / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_DOMAIN_ID", str(next_domain()))
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        assert run_all.main(["--config", str(REPO / "config/paper_disturbed.yaml"), "--output", str(out),
                             "--in-process", "--no-report", "-p", "scenario.duration:=1.0"]) == 0
    return out


# The listener keeps every sample (reliable flow control holds a fast writer back instead of the
# reader's history dropping the oldest), so what it got is what was sent, however slowly it spins.
KEEP_EVERY_SAMPLE = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Listener:
    """A test-side node collecting raw messages on some topics."""

    def __init__(self, topics):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("test_listener", context=self.ctx)
        self.got = {t: [] for t in topics}
        self.arrival = {t: [] for t in topics}          # monotonic receive times

        def on(t, data):
            self.got[t].append(data)
            self.arrival[t].append(time.monotonic())
        self.subs = {t: self.node.create_subscription(_message_class(type_name), t,
                                                      lambda data, t=t: on(t, data), KEEP_EVERY_SAMPLE, raw=True)
                     for t, type_name in topics.items()}
        self.ex = make_executor(context=self.ctx)
        self.ex.add_node(self.node)

    def wait_matched(self, topic, timeout=120):
        """Discovery: wait until a publisher of ``topic`` is matched (never a guessed sleep)."""
        end = time.monotonic() + timeout
        while self.subs[topic].get_publisher_count() < 1:
            assert time.monotonic() < end, f"no publisher on {topic}"
            self.ex.spin_once(timeout_sec=0.02)

    def spin_while(self, *procs, timeout=600):
        """Spin until every one of ``procs`` has exited, then take what they sent: a publisher of
        ours exits only once its samples are acknowledged, i.e. in this reader's history."""
        end = time.monotonic() + timeout
        while any(p.poll() is None for p in procs) and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.02)
        self.drain()

    def drain(self):
        """Spin until a spin brings nothing new (the samples already here are taken)."""
        count = -1
        while count != sum(map(len, self.got.values())):
            count = sum(map(len, self.got.values()))
            for _ in range(5):
                self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _tool(name, *args):
    return subprocess.Popen([sys.executable, "-m", f"smrac_ros.tools.{name}", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def _deserialize(raws, type_name):
    from rclpy.serialization import deserialize_message
    cls = _message_class(type_name)
    return [deserialize_message(r, cls) for r in raws]


def rerun_controller(run_dir, replayed, command_topic):
    """A fresh controller_node process on ``run_dir/scenario.yaml``, fed ``run_dir/run.mcap``'s
    ``replayed`` topics by ``replay --step-on command_topic``: its commands (Vector3Stamped messages)."""
    listener = Listener({command_topic: "geometry_msgs/msg/Vector3Stamped"})
    ctrl = subprocess.Popen([sys.executable, "-m", "smrac_ros.nodes.controller_node", "--ros-args",
                             "--params-file", str(run_dir / "scenario.yaml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        listener.wait_matched(command_topic)
        rep = _tool("replay", run_dir / "run.mcap", "--topics", *replayed, "--rate", "0",
                    "--step-on", command_topic, "--quiet")
        listener.spin_while(rep, ctrl)
        assert rep.wait() == 0, rep.stderr.read()
        assert ctrl.wait() == 0, ctrl.stderr.read()
        return _deserialize(listener.got[command_topic], "geometry_msgs/msg/Vector3Stamped")
    finally:
        listener.close()
        if ctrl.poll() is None:
            ctrl.terminate()
            ctrl.wait()


def test_rerun_controller_against_recorded_data_reproduces_its_commands(recorded):
    """Replay /aircraft/* and /reference/* in lockstep into a fresh controller_node: its
    /controller/surfaces equal the recorded ones (the regression test after changing the law)."""
    live = rerun_controller(recorded, ("/aircraft/*", "/reference/*"), "/controller/surfaces")
    rec = read_topics(recorded / "run.mcap")["/controller/surfaces"]
    assert len(live) == len(rec) == 101
    v = lambda m: [m.vector.x, m.vector.y, m.vector.z]
    assert [m.header.stamp.nanosec for m in live] == [m.header.stamp.nanosec for _, m in rec]
    assert np.abs(np.array([v(m) for m in live]) - np.array([v(m) for _, m in rec])).max() <= 1e-12


def test_replay_shows_a_subscriber_the_run_as_recorded_with_its_own_clock(recorded):
    topics = {"/aircraft/attitude": "geometry_msgs/msg/Vector3Stamped", "/clock": "rosgraph_msgs/msg/Clock",
              "/controller/estimates": "std_msgs/msg/Float64MultiArray"}
    listener = Listener(topics)
    try:
        rep = _tool("replay", recorded / "run.mcap", "--rate", "2", "--exclude", "/reference/*", "--quiet",
                    "--wait-for", *topics)
        # waiting for the listener to be matched is the replayer's job (it was up before it started)
        listener.spin_while(rep)
        assert rep.wait() == 0, rep.stderr.read()
        span = listener.arrival["/clock"][-1] - listener.arrival["/clock"][0]
    finally:
        listener.close()
    rec = read_topics(recorded / "run.mcap")
    for topic in ("/aircraft/attitude", "/controller/estimates"):
        live = _deserialize(listener.got[topic], topics[topic])
        assert len(live) == len(rec[topic])
        for a, (_, b) in zip(live, rec[topic]):
            assert a == b, topic
    clock = [c.clock.sec * 10**9 + c.clock.nanosec for c in _deserialize(listener.got["/clock"], topics["/clock"])]
    assert clock == [t for t, _ in rec["/clock"]]              # one tick per stamp, not the recorded /clock too
    assert span >= 0.25          # 1 s of sim time at rate 2 (0.5 s): paced, not dumped (that takes milliseconds)


@pytest.mark.parametrize("tool", ["replay", "report"])
@pytest.mark.parametrize("kind", ["truncated", "not_mcap", "missing"])
def test_bad_recording_is_a_one_line_error(recorded, tmp_path, tool, kind):
    path = tmp_path / "bad.mcap"
    if kind == "truncated":
        path.write_bytes((recorded / "run.mcap").read_bytes()[:50_000])
    elif kind == "not_mcap":
        path.write_text("this is not an MCAP file\n")
    proc = _tool(tool, path)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert len(err.strip().splitlines()) == 1 and str(path) in err and "Traceback" not in err


def test_offline_report_equals_the_in_process_metrics_and_overlays_two_runs(recorded, tmp_path):
    other = tmp_path / "noadapt"
    assert run_all.main(["--config", str(REPO / "config/paper_no_adaptation.yaml"), "--output", str(other),
                         "--in-process", "--no-report", "-p", "scenario.duration:=1.0"]) == 0
    out = tmp_path / "report"
    proc = _tool("report", recorded / "run.mcap", other / "run.mcap", "--output", out)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"paper_disturbed", "paper_no_adaptation"}
    for name in ("fig1_reference.png", "errors_pqr_alpha.png", "errors_beta_phi_theta_psi.png", "controls.png"):
        assert (out / name).stat().st_size > 10_000
    sc = Scenario.from_yaml(recorded / "scenario.yaml")
    o = build(sc)
    sim = run_sampled(sc, airframe.run_objects(sc, objects=o))
    expected = metrics(sim, phases(sim.t, sc["maneuver.roll_in_start"], sc["maneuver.roll_duration"],
                                   o.maneuver.roll_out_start))
    got = summary["paper_disturbed"]
    for phase, errs in expected["errors"].items():
        for lab, v in errs.items():
            assert got["errors"][phase][lab]["peak"] == pytest.approx(v["peak"], abs=1e-9), (phase, lab)
    assert got["estimates"] == pytest.approx(expected["estimates"], abs=1e-9)


def test_replay_loop_restarts_the_timeline_until_ctrl_c(recorded):
    import signal
    listener = Listener({"/clock": "rosgraph_msgs/msg/Clock"})
    try:
        rep = _tool("replay", recorded / "run.mcap", "--rate", "5", "--loop", "--topics", "/aircraft/state",
                    "--quiet")
        end = time.monotonic() + 600
        while len(listener.got["/clock"]) < 250 and time.monotonic() < end:   # 101 stamps per pass
            listener.ex.spin_once(timeout_sec=0.02)
        rep.send_signal(signal.SIGINT)
        assert rep.wait(timeout=30) == 130
        clock = [c.clock.sec * 10**9 + c.clock.nanosec for c in _deserialize(listener.got["/clock"],
                                                                              "rosgraph_msgs/msg/Clock")]
    finally:
        listener.close()
    # every time the clock goes back, it goes back to the recording's start. The replay's writers keep
    # the last 100 samples; at 5x (500 samples/s) the listener would have to stall 200 ms to lose one,
    # so "the start" is the first tenth of the timeline rather than exactly the first stamp
    restarts = [b for a, b in zip(clock, clock[1:]) if b < a]
    assert len(restarts) >= 1 and all(b <= 0.1 * max(clock) for b in restarts), restarts


def test_report_refuses_an_output_directory_it_cannot_use(recorded, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (blocker, blocker / "sub", tmp_path / "missing" / "sub"):
        proc = _tool("report", recorded / "run.mcap", "--output", out)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 2 and str(out) in err and len(err.strip().splitlines()) == 1
