"""controller_node in timer mode against a plant that is not ours (the controller in your own graph: timer mode), and /diagnostics."""

import random
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.time import Time as RosTime
from std_msgs.msg import Float64MultiArray

from smrac_ros.nodes.controller_node import ControllerNode
from smrac_ros.ros import diagnostics
from smrac_ros.ros.conversions import labelled_array
from support.topics import REFERENCE_LAYOUT, STATE_LAYOUT
from smrac_ros.ros.lockstep import make_executor, scenario_overrides
from smrac_ros.scenario import Scenario
from smrac_ros.aircraft.build import build
from support.ros_calls import call_service


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _timer_controller(use_sim_time=False, **overrides):
    sc = Scenario.from_yaml("config/paper_ideal.yaml", {"controller.mode": "timer", **overrides})
    # use_sim_time false: the controller's clock is the wall clock, as on a vehicle
    return sc, ControllerNode(parameter_overrides=scenario_overrides(sc, use_sim_time))


def test_timer_mode_keeps_its_rate_on_jittery_lossy_inputs_freezes_when_stale_and_resumes(ros):
    """On someone else's /clock (use_sim_time), stepped 1 ms at a time by the test, which waits for the
    controller at each step: the controller's rate, staleness and resumption are exact in sim time,
    however slowly a loaded machine runs (on the wall clock a late period is skipped, not made up)."""
    from rosgraph_msgs.msg import Clock
    sc, ctrl = _timer_controller(**{"controller.max_input_age_s": 0.05}, use_sim_time=True)
    assert ctrl.get_parameter("use_sim_time").value
    o = build(sc)
    x = (o.maneuver.initial_state() + np.radians([3.0, 2.0, -2.0, 0, 0, 0, 0, 0])).tolist() + [0.0, 0.0, 0.0]
    ref = o.maneuver.sample(0.0).as_vector().tolist()
    feeder = rclpy.create_node("someone_elses_plant")
    # default QoS (reliable, volatile): what an ordinary publisher offers
    pub_state = feeder.create_publisher(Float64MultiArray, "/aircraft/state", 10)
    pub_ref = feeder.create_publisher(Float64MultiArray, "/reference/state", 10)
    pub_clock = feeder.create_publisher(Clock, "/clock", 10)
    stamps, diag_levels = [], []
    feeder.create_subscription(Vector3Stamped, "/controller/surfaces",
                               lambda m: stamps.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                                        (m.vector.x, m.vector.y, m.vector.z))), 1000)
    feeder.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diag_levels.append(m.status[0].level[0]), 10)
    ex = make_executor()
    ex.add_node(ctrl)
    ex.add_node(feeder)
    period_ns = ctrl.dt_ns
    for pub in (pub_state, pub_ref, pub_clock):                # discovery: every reader matched
        while pub.get_subscription_count() < 1:
            ex.spin_once(timeout_sec=0.02)
    rng = random.Random(3)
    A_hat = []                         # A_hat at the end of each phase
    clock = {"t": 0, "next_pub": 0}

    def spin_until(done):
        while not done():
            ex.spin_once(timeout_sec=0.05)

    def feed(seconds, publish=True):
        for _ in range(round(seconds * 1000)):
            t = clock["t"] = clock["t"] + 1_000_000
            if publish and t >= clock["next_pub"]:
                if rng.random() > 0.1:                                    # 10 % dropped
                    pub_state.publish(labelled_array(STATE_LAYOUT, t, x))
                    pub_ref.publish(labelled_array(REFERENCE_LAYOUT, t, ref))
                    spin_until(lambda: all(ctrl.latest[k] is not None and ctrl.latest[k][0] == t
                                           for k in ("/aircraft/state", "/reference/state")))
                clock["next_pub"] += 10_000_000 + rng.randrange(-4, 5) * 1_000_000   # 100 Hz, +-4 ms jitter
            pub_clock.publish(Clock(clock=RosTime(nanoseconds=t).to_msg()))
            spin_until(lambda: ctrl.get_clock().now().nanoseconds == t)
            if t % period_ns == 0:                     # a period ends: its command arrives
                spin_until(lambda: stamps and stamps[-1][0] == t)
        A_hat.append(ctrl.controller.smrac.A_hat.copy())

    feed(0.5)                                          # first fresh inputs
    t1 = clock["t"]
    feed(3.0)
    t2 = clock["t"]
    ticks = [t for t, _ in stamps if t1 < t <= t2]
    assert len(ticks) == 300 and np.all(np.diff(ticks) == period_ns)       # 100 Hz, every period
    assert not ctrl.stale and not np.array_equal(A_hat[0], A_hat[1])      # acting and adapting
    # the plant goes silent: stale after max_input_age_s, estimates frozen, surfaces held, ERROR
    feed(0.1, publish=False)
    t_stale = clock["t"]
    feed(0.6, publish=False)
    assert ctrl.stale and np.array_equal(A_hat[2], A_hat[3])
    held = [u for t, u in stamps if t > t_stale]
    assert len(set(held)) == 1 and len(held) == 60                         # still at its rate
    assert ctrl.diagnostic_report()[0] == diagnostics.ERROR
    ctrl.publish_diagnostics()
    spin_until(lambda: diagnostics.ERROR in diag_levels)
    # fresh data again: it resumes by itself
    feed(1.0)
    assert not ctrl.stale and not np.array_equal(A_hat[3], A_hat[4])
    # (a plant that never responds makes B_hat drift: sigma_min may WARN or ERROR, but not for staleness)
    assert "stale" not in ctrl.diagnostic_report()[1]
    ex.shutdown()
    ctrl.destroy_node()
    feeder.destroy_node()


def test_timer_mode_without_inputs_holds_zero_surfaces_and_reports_error(ros):
    _, ctrl = _timer_controller()
    ex = make_executor()
    ex.add_node(ctrl)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    level, message, values = ctrl.diagnostic_report()
    assert level == diagnostics.ERROR and "no input yet" in message and values["input_age_s"] == "n/a"
    assert ctrl.k == 0 and ctrl._held_u == [0.0, 0.0, 0.0]
    ex.shutdown()
    ctrl.destroy_node()


def test_every_node_publishes_its_status_on_diagnostics(ros):
    from smrac_ros.nodes.plant_node import PlantNode
    from smrac_ros.nodes.reference_node import ReferenceNode
    from smrac_ros.ros.lockstep import scenario_overrides
    sc = Scenario.from_yaml("config/paper_disturbed.yaml", {"scenario.duration": 0.5})
    nodes = [n(parameter_overrides=scenario_overrides(sc)) for n in (PlantNode, ReferenceNode, ControllerNode)]
    listener = rclpy.create_node("diagnostics_listener")
    got = {}
    listener.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: got.update({s.name: (s.level[0], s.message, {v.key: v.value for v in s.values})
                                                       for s in m.status}), 10)
    ex = make_executor()
    for n in nodes + [listener]:
        ex.add_node(n)
    plant = nodes[0]
    airframe = plant.objects.own.plant                                      # the airplane behind the loop's view
    airframe.surfaces = airframe.params.surface_max.copy()                   # every surface on its stop
    deadline = time.monotonic() + 120.0
    while len(got) < 3 and time.monotonic() < deadline:
        for n in nodes:
            n.publish_diagnostics()
        ex.spin_once(timeout_sec=0.05)
    assert set(got) == {"smrac_ros/plant_node", "smrac_ros/reference_node", "smrac_ros/controller_node"}
    level, message, values = got["smrac_ros/plant_node"]
    assert level == diagnostics.WARN and "aileron, rudder, elevator" in message and values["steps"] == "0"
    level, _, values = got["smrac_ros/controller_node"]
    assert level == diagnostics.OK and values["adaptation"] == "True"
    assert float(values["sigma_min_B_hat"]) > 0
    assert got["smrac_ros/reference_node"][0] == diagnostics.OK
    nodes[2].fail("watchdog: test")
    nodes[2].publish_diagnostics()
    deadline = time.monotonic() + 120.0
    while got["smrac_ros/controller_node"][0] != diagnostics.ERROR and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    assert got["smrac_ros/controller_node"][1] == "failed: watchdog: test"
    ex.shutdown()
    for n in nodes + [listener]:
        n.destroy_node()


def test_managed_controller_walks_every_lifecycle_transition(ros):
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    sc, ctrl = _timer_controller(**{"controller.managed": True})
    o = build(sc)
    x = (o.maneuver.initial_state() + np.radians([3.0, 2.0, -2.0, 0, 0, 0, 0, 0])).tolist() + [0.0] * 3
    ref = o.maneuver.sample(0.0).as_vector().tolist()
    manager = rclpy.create_node("lifecycle_manager")
    pub_state = manager.create_publisher(Float64MultiArray, "/aircraft/state", 10)
    pub_ref = manager.create_publisher(Float64MultiArray, "/reference/state", 10)
    surfaces = []
    manager.create_subscription(Vector3Stamped, "/controller/surfaces", surfaces.append, 1000)
    ex = make_executor()
    ex.add_node(ctrl)
    ex.add_node(manager)

    def call(srv_type, name, request):
        return call_service(ex, manager, srv_type, name, request)

    def transition(tid):
        assert call(ChangeState, "/controller_node/change_state",
                    ChangeState.Request(transition=Transition(id=tid))).success, tid
        return call(GetState, "/controller_node/get_state", GetState.Request()).current_state.id

    def feed(seconds=None, until=None):
        """Fresh inputs at about 100 Hz for ``seconds``, or until ``until()`` (a loaded machine sets the pace)."""
        end = time.monotonic() + (seconds if seconds is not None else 600.0)
        while time.monotonic() < end and not (until is not None and until()):
            now = manager.get_clock().now().nanoseconds
            pub_state.publish(labelled_array(STATE_LAYOUT, now, x))
            pub_ref.publish(labelled_array(REFERENCE_LAYOUT, now, ref))
            stop = time.monotonic() + 0.01
            while time.monotonic() < stop:
                ex.spin_once(timeout_sec=0.002)

    assert call(GetState, "/controller_node/get_state", GetState.Request()).current_state.id == State.PRIMARY_STATE_UNCONFIGURED
    assert ctrl.controller is None and ctrl.count_publishers("/controller/surfaces") == 0
    assert transition(Transition.TRANSITION_CONFIGURE) == State.PRIMARY_STATE_INACTIVE
    feed(0.4)
    assert ctrl.controller is not None and surfaces == []                   # configured, not acting
    assert transition(Transition.TRANSITION_ACTIVATE) == State.PRIMARY_STATE_ACTIVE
    feed(until=lambda: len(surfaces) > 20)
    assert len(surfaces) > 20
    assert transition(Transition.TRANSITION_DEACTIVATE) == State.PRIMARY_STATE_INACTIVE
    kept = ctrl.controller.smrac.A_hat.copy()
    n_before = len(surfaces)
    feed(0.4)
    assert len(surfaces) <= n_before + 1                                      # at most one in flight
    np.testing.assert_array_equal(ctrl.controller.smrac.A_hat, kept)         # estimates kept
    assert not np.array_equal(kept, ctrl.controller.smrac.A_0)               # ... and they had learned
    assert transition(Transition.TRANSITION_ACTIVATE) == State.PRIMARY_STATE_ACTIVE
    feed(until=lambda: len(surfaces) > n_before + 10)
    assert len(surfaces) > n_before + 10 and not np.array_equal(ctrl.controller.smrac.A_hat, kept)
    assert transition(Transition.TRANSITION_DEACTIVATE) == State.PRIMARY_STATE_INACTIVE
    assert transition(Transition.TRANSITION_CLEANUP) == State.PRIMARY_STATE_UNCONFIGURED
    assert ctrl.controller is None and ctrl.count_publishers("/controller/surfaces") == 0
    assert transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN) == State.PRIMARY_STATE_FINALIZED
    ex.shutdown()
    ctrl.destroy_node()
    manager.destroy_node()


def test_run_all_real_time_paces_the_stack_on_the_plants_clock(tmp_path):
    """--real-time 2: the plant runs free at 2x real time; the controller and the reference act on
    their timers on its /clock, and the airplane still flies the maneuver."""
    import json
    from smrac_ros.tools import run_all
    from smrac_ros.tools.mcap_run import read_topics
    import gc
    out = tmp_path / "paced"
    # At 5x (500 steps/s on one executor in this long-lived test process) a stall of the executor (a
    # garbage collection of what earlier tests left, the machine's other work) cost 75 of 400 commands
    # once in a full CI run. 2x leaves each step 5 ms; the collector is also held off meanwhile.
    gc.collect()
    gc.disable()
    try:
        code = run_all.main(["--config", "config/paper_disturbed.yaml", "--output", str(out), "--in-process",
                             "--real-time", "2", "-p", "scenario.duration:=4.0"])
    finally:
        gc.enable()
    assert code == 0
    sc = Scenario.from_yaml(out / "scenario.yaml")
    assert sc["controller.mode"] == sc["reference.mode"] == "timer" and sc["plant.real_time_factor"] == 2.0
    info = json.loads((out / "run.json").read_text())
    # Paced by the wall clock: never faster than 2x. How much slower, and how many periods the timers
    # skip, is the machine's load (a late period is skipped, not made up), so neither is held tight.
    assert info["stepping_s"] >= 0.95 * 4.0 / 2
    topics = read_topics(out / "run.mcap")
    assert len(topics["/clock"]) == sc.steps + 1
    assert len(topics["/controller/surfaces"]) >= 0.5 * sc.steps                 # the controller flew it
    state = {m.data[0]: np.array(m.data[1:4]) for _, m in topics["/aircraft/state"]}
    ref = {m.data[0]: np.array(m.data[1:4]) for _, m in topics["/reference/state"]}
    errors = np.degrees([state[t] - ref[t] for t in sorted(set(state) & set(ref))])
    assert len(errors) >= 0.5 * sc.steps and np.abs(errors).max() < 8.0
