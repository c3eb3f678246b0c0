"""Lockstep under slowed nodes, and node parameters as the ROS user sees them."""

import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from smrac_ros.nodes.controller_node import ControllerNode
from smrac_ros.nodes.plant_node import PlantNode
from smrac_ros.nodes.reference_node import ReferenceNode
from smrac_ros.scenario import Scenario
from smrac_ros.systems import run_sampled
from smrac_ros.tools import run_all
from smrac_ros.tools.mcap_run import record_from_mcap

REPO = Path(__file__).resolve().parents[2]


def _slowed(method, rng, max_s):
    def wrapper(self, *args):
        time.sleep(rng.uniform(0.0, max_s))
        return method(self, *args)
    return wrapper


@pytest.mark.parametrize("slow", ["controller", "reference", "plant"])
def test_lockstep_holds_when_a_node_is_slowed(tmp_path, monkeypatch, slow):
    """Random 0-4 ms delays in one node's callbacks change nothing in the recorded run."""
    rng = random.Random(7)
    target = {"controller": (ControllerNode, "_maybe_act"), "reference": (ReferenceNode, "_on_clock"),
              "plant": (PlantNode, "_on_command")}[slow]
    monkeypatch.setattr(target[0], target[1], _slowed(getattr(*target), rng, 0.004))
    out = tmp_path / "run"
    code = run_all.main(["--config", str(REPO / "config/paper_disturbed.yaml"), "--output", str(out),
                         "--in-process", "--no-report", "-p", "scenario.duration:=0.5"])
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    rec = record_from_mcap(out / "run.mcap", sc)
    sim = run_sampled(sc)
    np.testing.assert_allclose(rec.x, sim.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.u, sim.u, rtol=0, atol=1e-9)


def _run_node(name, *ros_args, timeout=60):
    return subprocess.run([sys.executable, "-m", f"smrac_ros.nodes.{name}", "--ros-args", *ros_args],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)


@pytest.mark.parametrize("name, param, value, words", [
    ("controller_node", "controller.lam", "-1.0", ["controller.lam", "-1.0"]),          # below its range
    ("plant_node", "scenario.control_rate_hz", "0.0", ["scenario.control_rate_hz"]),
    ("reference_node", "aircraft.parameter_set", "Z", ["aircraft.parameter_set", "Z"]),  # not a choice
    ("controller_node", "controller.Am_diag", "[1.0, -3.0, -3.0]", ["Am"]),            # not Hurwitz
])
def test_node_refuses_an_invalid_parameter_at_startup_naming_it(name, param, value, words):
    proc = _run_node(name, "--params-file", str(REPO / "config/paper_disturbed.yaml"), "-p", f"{param}:={value}")
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{name}: invalid parameter")
    for w in words:
        assert w in last, last
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("name, config, param, words", [
    # another system's key, which this node does not declare: rclpy alone would drop it without a word
    ("plant_node", "spacecraft_disturbed.yaml", "maneuver.load_factor:=5.0",
     "maneuver.load_factor: system spacecraft does not read this key, so 5.0 would change nothing"),
    ("controller_node", "paper_disturbed.yaml", "spacecraft.wheels:=true",
     "spacecraft.wheels: system aircraft does not read this key, so True would change nothing"),
    ("reference_node", "paper_disturbed.yaml", "pointmass.mass:=2.0", "pointmass.mass: unknown scenario key"),
    # ... but at its default it is no choice (an older file that carried every system's keys): the node starts
    ("plant_node", "spacecraft_disturbed.yaml", "maneuver.load_factor:=9.0", None),
])
def test_node_refuses_a_key_its_system_does_not_have(name, config, param, words):
    if words is None:        # the node gets past its parameters: it waits for its peers, and the watchdog ends it
        proc = _run_node(name, "--params-file", str(REPO / "config" / config), "-p", param,
                         "-p", "ros.startup_timeout_s:=1.0")
        assert "invalid parameter" not in proc.stderr and "watchdog: nothing from" in proc.stderr, proc.stderr
        return
    proc = _run_node(name, "--params-file", str(REPO / "config" / config), "-p", param)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{name}: invalid parameter: {words}"), last
    assert "Traceback" not in proc.stderr


def test_parameters_are_declared_with_descriptions_and_ranges():
    import rclpy
    from smrac_ros.ros.lockstep import scenario_overrides
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml")
        node = ControllerNode(parameter_overrides=scenario_overrides(sc), context=ctx)
        (lam,) = node.describe_parameters(["controller.lam"])
        assert lam.description and lam.floating_point_range and lam.floating_point_range[0].from_value > 0
        (rate,) = node.describe_parameters(["scenario.control_rate_hz"])
        assert rate.floating_point_range
        assert node.get_parameter("use_sim_time").value is True
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_reference_past_its_plan_streams_the_same_samples(tmp_path, monkeypatch):
    """The reference node plans PLAN_STEPS samples ahead and streams the rest: one sequence."""
    import smrac_ros.nodes.reference_node as reference_node
    monkeypatch.setattr(reference_node, "PLAN_STEPS", 37)
    out = tmp_path / "run"
    assert run_all.main(["--config", str(REPO / "config/paper_disturbed.yaml"), "--output", str(out),
                         "--in-process", "--no-report", "-p", "scenario.duration:=1.0"]) == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    rec = record_from_mcap(out / "run.mcap", sc)
    sim = run_sampled(sc)
    np.testing.assert_array_equal(rec.ref, sim.ref)
    np.testing.assert_array_equal(rec.x, sim.x)


def test_node_clocks_run_on_sim_time_from_the_lockstep(monkeypatch):
    """use_sim_time holds: each node's ROS clock reads t_k while it handles step k, at the end
    t_N, and no node keeps a second /clock subscription of its own (only the reference's)."""
    import rclpy
    from smrac_ros.ros.lockstep import make_executor, scenario_overrides, spin_until_finished
    seen = []
    act = ControllerNode._maybe_act

    def watched(self):
        k = self.k
        act(self)
        if self.k == k + 1:                                          # it acted on step k
            seen.append((k * self.dt_ns, self.get_clock().now().nanoseconds))
    monkeypatch.setattr(ControllerNode, "_maybe_act", watched)
    sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml",
                            {"scenario.duration": 0.2, "ros.expected_recorders": 0})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        nodes = [cls(parameter_overrides=scenario_overrides(sc), context=ctx)
                 for cls in (PlantNode, ReferenceNode, ControllerNode)]
        ex = make_executor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        assert spin_until_finished(ex, nodes) is None
        for n in nodes:
            assert n.get_parameter("use_sim_time").value is True
            assert n.get_clock().ros_time_is_active
            assert n.get_clock().now().nanoseconds == sc.steps * sc.dt_ns, n.get_name()
        assert nodes[0].count_subscribers("/clock") == 1            # the reference node's trigger
        assert seen == [(k * sc.dt_ns, k * sc.dt_ns) for k in range(sc.steps + 1)]
        for n in nodes:
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_plant_holds_for_a_lagging_recorder_and_the_run_is_unchanged(tmp_path, monkeypatch):
    """Flow control: with a window equal to the report interval the plant has to wait for
    /smrac/recorder_progress again and again; the recording is still complete and exact."""
    from smrac_ros.nodes import plant_node
    from smrac_ros.ros import recorder
    monkeypatch.setattr(plant_node, "RECORDER_WINDOW", 11)      # the least that cannot deadlock
    monkeypatch.setattr(recorder, "PROGRESS_EVERY", 11)
    releases = []
    on_progress = PlantNode._on_recorder_progress

    def counted(self, msg):
        held = self._held
        on_progress(self, msg)
        if held and not self._held:
            releases.append(self.k)
    monkeypatch.setattr(PlantNode, "_on_recorder_progress", counted)
    out = tmp_path / "run"
    code = run_all.main(["--config", str(REPO / "config/paper_disturbed.yaml"), "--output", str(out),
                         "--in-process", "--no-report", "-p", "scenario.duration:=1.0"])
    assert code == 0
    assert len(releases) >= 5, releases
    sc = Scenario.from_yaml(out / "scenario.yaml")
    rec = record_from_mcap(out / "run.mcap", sc)
    sim = run_sampled(sc)
    np.testing.assert_allclose(rec.x, sim.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.u, sim.u, rtol=0, atol=1e-9)


def _spin_until(ex, cond, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, what
        ex.spin_once(timeout_sec=0.02)


def test_plant_starts_only_after_every_peer_says_its_inputs_are_matched():
    """The start handshake: with the controller's inputs and command matched on the graph but no
    word from it on /smrac/ready, the plant waits (and names what for); once the controller says
    it is ready, step 0 goes out, and the announcements of both peers end at their first input."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64MultiArray
    from smrac_ros.ros.lockstep import LOCKSTEP_QOS, ReadyAnnouncer, make_executor, scenario_overrides
    sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml",
                            {"scenario.duration": 0.2, "ros.expected_recorders": 0})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        plant = PlantNode(parameter_overrides=scenario_overrides(sc), context=ctx)
        reference = ReferenceNode(parameter_overrides=scenario_overrides(sc), context=ctx)
        stand_in = rclpy.create_node("controller_node", context=ctx)        # a controller that is not ready yet
        stand_in.create_publisher(Vector3Stamped, "/controller/surfaces", LOCKSTEP_QOS)
        states = []
        inputs = [stand_in.create_subscription(Float64MultiArray, "/aircraft/state", states.append, LOCKSTEP_QOS),
                  stand_in.create_subscription(Float64MultiArray, "/reference/state", lambda _m: None, LOCKSTEP_QOS)]
        says_ready = [False]
        announcer = ReadyAnnouncer(stand_in, "controller", inputs, when=lambda: says_ready[0])
        ex = make_executor(context=ctx)
        for n in (plant, reference, stand_in):
            ex.add_node(n)
        _spin_until(ex, lambda: plant.ready["reference"] and announcer.matched() and plant.publishers_matched(plant._needs)
                    and plant._command_sub.get_publisher_count() >= 1, 120.0, "the reference's word and the matches")
        for _ in range(20):                                     # the plant's start check runs every 20 ms
            ex.spin_once(timeout_sec=0.02)
        assert not plant.started and states == []
        assert plant._waiting_for == "controller_node (/smrac/ready)"
        assert not reference.ready_announcer.stopped            # still saying it: it has had no input yet
        says_ready[0] = True
        _spin_until(ex, lambda: plant.started and states, 120.0, "step 0 after the controller's word")
        assert plant.ready["controller"] == {announcer.token}
        _spin_until(ex, lambda: reference.ready_announcer.stopped, 120.0, "the reference's first /clock")
        for n in (plant, reference, stand_in):
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_a_peer_says_it_is_ready_only_once_its_inputs_are_matched_from_its_side():
    """ReadyAnnouncer: silent while an input has no matched publisher, repeating once it has,
    silent again after stop() (the node's first input)."""
    import rclpy
    from std_msgs.msg import Float64MultiArray, String
    from smrac_ros.ros.lockstep import LOCKSTEP_QOS, READY_QOS, READY_TOPIC, ReadyAnnouncer, make_executor, parse_ready
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        peer = rclpy.create_node("peer", context=ctx)
        sub = peer.create_subscription(Float64MultiArray, "/input", lambda _m: None, LOCKSTEP_QOS)
        announcer = ReadyAnnouncer(peer, "reference", [sub])
        sent = []                                                # what the announcer published
        publish = announcer._publisher.publish
        announcer._publisher.publish = lambda msg: (sent.append(msg), publish(msg))
        heard = []
        listener = rclpy.create_node("listener", context=ctx)
        listener.create_subscription(String, READY_TOPIC, lambda m: heard.append(parse_ready(m.data)), READY_QOS)
        ex = make_executor(context=ctx)
        ex.add_node(peer)
        ex.add_node(listener)
        _spin_until(ex, lambda: listener.count_publishers(READY_TOPIC) == 1, 120.0, "the announcer's publisher")
        for _ in range(25):                                    # 0.5 s: ten announcement periods
            ex.spin_once(timeout_sec=0.02)
        assert heard == [] and not announcer.matched()
        writer = listener.create_publisher(Float64MultiArray, "/input", LOCKSTEP_QOS)
        _spin_until(ex, lambda: len(heard) >= 3, 120.0, "repeated announcements once matched")
        assert set(heard) == {("reference", announcer.token)}
        assert announcer.token.startswith("/peer@")
        announcer.stop()
        n = len(sent)
        _spin_until(ex, lambda: len(heard) == n, 60.0, "what was in flight at stop()")
        for _ in range(25):                                     # 0.5 s: ten announcement periods
            ex.spin_once(timeout_sec=0.02)
        assert len(sent) == len(heard) == n
        del writer
        for n_ in (peer, listener):
            n_.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_no_lockstep_node_creates_a_clock_subscription_but_the_reference(monkeypatch):
    """use_sim_time without rclpy's TimeSource ever subscribing to /clock in the plant or the
    controller, not even for a moment: a short-lived reader there is one the plant could count as
    the reference's before the reference is up."""
    import rclpy
    from rclpy.node import Node
    from smrac_ros.ros.lockstep import scenario_overrides
    created = []
    create = Node.create_subscription

    def recorded(self, msg_type, topic, *args, **kw):
        created.append((self.get_name(), topic))
        return create(self, msg_type, topic, *args, **kw)
    monkeypatch.setattr(Node, "create_subscription", recorded)
    sc = Scenario.from_yaml(REPO / "config/paper_disturbed.yaml", {"scenario.duration": 0.2})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        nodes = [cls(parameter_overrides=scenario_overrides(sc), context=ctx)
                 for cls in (PlantNode, ReferenceNode, ControllerNode)]
        assert [name for name, topic in created if topic == "/clock"] == ["reference_node"]
        assert all(n.get_parameter("use_sim_time").value and n.get_clock().ros_time_is_active for n in nodes)
        for n in nodes:
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
