"""Shared machinery of the three nodes: QoS, parameters, wall-clock watchdog, the Jazzy main idiom.

Lockstep protocol (one step k, sim time t_k = k * dt_ns; a system named N whose input is I, the system's
input name ``System.input_name``: /N/* and /controller/I, ``smrac_ros.ros.system_topics``)::

  plant      publishes /clock(t_k) and /N/* stamped t_k
  reference  on /clock(t_k): publishes /reference/* stamped t_k
  controller when /N/state(t_k) and /reference/state(t_k) are both in: publishes
             /controller/I, /estimates stamped t_k, steps its estimates, publishes /diagnostics
  plant      on /controller/I(t_k): publishes /clock(t_k+1) (so the reference works on
             step k+1 while the plant integrates), integrates to t_k+1, publishes /N/*

Every step is triggered by a message, never by a timer, so a run is deterministic.

Start handshake: the plant publishes step 0 only when every lockstep peer (reference, controller,
the recorders) has said on ``/smrac/ready`` that each of its inputs is matched *from its own side*
(``Subscription.get_publisher_count``). The writer's side alone is not enough: a writer can
count a reader that is not the peer's (a short-lived one, another node's), and a reader that
joins late can miss transient-local samples (seen here: about one run in 250 on a loaded machine
lost /clock(t_0) to the reference, and the run ended on a watchdog; Fast DDS issue 3822). A peer
repeats its announcement until its first input arrives, since the announcement itself can be
lost the same way.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.time import Time as RosTime
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import String

from smrac_ros.errors import SetupError
from smrac_ros.ros import diagnostics
from smrac_ros.ros.dds_profile import DdsProfileError, use_dds_profile
from smrac_ros.ros.domain import ForeignPublishers
from smrac_ros.ros.memory import RssMonitor
from smrac_ros.ros.params import declare_scenario, scenario_from_parameters
from smrac_ros.scenario import Scenario

# Reliable, and transient-local with a short history so that a subscriber matched a moment
# late still receives the first messages of the run.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Timer mode takes the latest input from anyone's publisher: best effort and volatile match every
# publisher (reliable or not, volatile or transient-local), depth 1 keeps only the newest sample.
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)

# every topic of a run has exactly one publisher (see smrac_ros.ros.domain.ForeignPublishers)
HANDSHAKE_TOPICS = ("/smrac/recorder_progress",)     # the recorder's flow control, not recorded
FOREIGN_CHECK_S = 0.5                # how often each node looks for a second publisher (wall clock)

# The start handshake (module docstring): every peer publishes "<role> <token>" on it, not recorded.
READY_TOPIC = "/smrac/ready"
READY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
READY_PERIOD_S = 0.05                # how often a peer repeats it until its first input (wall clock)


class ReadyAnnouncer:
    """A lockstep peer's side of the start handshake.

    Every ``READY_PERIOD_S`` of wall time, once each of ``subscriptions`` has a matched publisher
    as the subscription itself sees it (and ``when()`` holds), publishes ``"<role> <token>"`` on
    ``/smrac/ready``; ``stop()`` (the node's first input: the run has started) ends it. The token
    tells one peer from another (the plant counts recorders by it) and begins with the node's
    fully qualified name. A node may create it before its other publishers (so that whoever sees
    those also sees this one, ``replay --step-on``) and ``watch`` its inputs once they exist.
    """

    def __init__(self, node: Node, role: str, subscriptions=(), when: Optional[Callable[[], bool]] = None) -> None:
        self.role = role
        self.token = f"{node.get_fully_qualified_name()}@{os.getpid()}:{id(node):x}"
        self._subscriptions = list(subscriptions)
        self._when = when or (lambda: True)
        self._publisher = node.create_publisher(String, READY_TOPIC, READY_QOS)
        self._timer = node.create_timer(READY_PERIOD_S, self._announce,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.stopped = False

    @property
    def entities(self) -> list:
        """The publisher and the timer (for a node that destroys what it created)."""
        return [self._publisher, self._timer]

    def watch(self, subscriptions) -> None:
        """Announce only once these inputs are matched too."""
        self._subscriptions.extend(subscriptions)

    def matched(self) -> bool:
        """True when there are inputs and every one has a publisher matched from the subscription's side."""
        return bool(self._subscriptions) and all(sub.get_publisher_count() >= 1 for sub in self._subscriptions)

    def _announce(self) -> None:
        if not self.stopped and self._when() and self.matched():
            self._publisher.publish(String(data=f"{self.role} {self.token}"))

    def stop(self) -> None:
        """No more announcements (the node's first lockstep input came)."""
        if not self.stopped:
            self.stopped = True
            self._timer.cancel()


def parse_ready(text: str):
    """(role, token) of a ``/smrac/ready`` message; None for anything else."""
    parts = text.split(" ", 1)
    return (parts[0], parts[1]) if len(parts) == 2 and parts[1] else None


def token_node(token: str) -> str:
    """The fully qualified name of the node a ``ReadyAnnouncer`` token is of."""
    return token.split("@", 1)[0]


def scenario_overrides(sc: Scenario, use_sim_time: Optional[bool] = True) -> List[Parameter]:
    """A Scenario as ``parameter_overrides`` (for nodes built in-process), with ``use_sim_time`` unless None.
    An empty list has no ROS type (rclpy takes it for bytes): such a key is left unset, which reads back
    as its default ``[]``."""
    clock = [] if use_sim_time is None else [Parameter("use_sim_time", value=use_sim_time)]
    return [Parameter(k, value=v) for k, v in sc.values.items() if v != []] + clock


class LockstepNode(Node):
    """Base of our nodes: declares the scenario, owns a wall-clock watchdog and a 'finished' flag.

    A node whose ``MODE_KEY`` scenario key says "timer" runs free on its ROS clock instead
    (``timer_mode``): ``use_sim_time`` is then the user's (sim time from /clock, or wall time),
    and the watchdog is off (stale inputs are the node's own business).
    """

    MODE_KEY: Optional[str] = None
    MUTABLE_KEYS: tuple = ()             # scenario keys that ``ros2 param set`` may change while running

    def __init__(self, name: str, parameter_overrides: Optional[List[Parameter]] = None, **kw) -> None:
        overrides = list(parameter_overrides or [])
        if self.MODE_KEY is None or all(p.value == "lockstep" for p in overrides if p.name == self.MODE_KEY):
            # a lockstep node sets use_sim_time itself, after its TimeSource is detached (below)
            overrides = [p for p in overrides if p.name != "use_sim_time"]
        super().__init__(name, parameter_overrides=overrides, **kw)
        declare_scenario(self, self.MUTABLE_KEYS)
        self.scenario = scenario_from_parameters(self)
        self.timer_mode = self.MODE_KEY is not None and self.scenario[self.MODE_KEY] == "timer"
        if not self.timer_mode:
            # detached first: set afterwards, use_sim_time makes the clock ROS time without the
            # TimeSource creating a /clock subscription that detaching would destroy again, a
            # short-lived reader the plant could count as the reference's
            self._drive_clock_from_lockstep()
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self.dt_ns = self.scenario.dt_ns
        self.steps = self.scenario.steps
        self.on_change: Optional[Callable[[], None]] = None    # called when finished/failure change
        self.paused = False                  # no watchdog (e.g. a managed node that is not active)
        self._finished = False
        self.failure: Optional[str] = None
        self._waiting_for = "startup"
        self._in_startup = True
        self.ready_announcer: Optional[ReadyAnnouncer] = None    # a lockstep peer's (announce_ready)
        self._last_progress = time.monotonic()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(0.1, self._check_watchdog, clock=self._wall)
        self.single_publisher_topics = HANDSHAKE_TOPICS      # each node adds its system's (SystemTopics)
        self._foreign = ForeignPublishers(self)
        self._foreign_check = self.create_timer(FOREIGN_CHECK_S, self._check_foreign, clock=self._wall)
        self.memory = RssMonitor()
        self._memory_timer = self.create_timer(1.0, self.memory.sample, clock=self._wall)
        # /diagnostics at 1 Hz of wall time (not recorded: its timing is the machine's, not the run's)
        self.steps_done = 0
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diagnostics_timer = self.create_timer(diagnostics.PERIOD_S, self.publish_diagnostics, clock=self._wall)

    def diagnostic_report(self) -> diagnostics.Report:
        """(level, message, values) of this node for /diagnostics; nodes add their own."""
        return diagnostics.OK, "OK", {"sim_time_s": self.get_clock().now().nanoseconds * 1e-9,
                                      "steps": self.steps_done}

    def publish_diagnostics(self) -> None:
        """One /diagnostics message with this node's status now."""
        self._pub_diagnostics.publish(diagnostics.diagnostic_array(
            self.get_clock().now().to_msg(), self.get_name(), self.diagnostic_report(), self.failure))

    def _drive_clock_from_lockstep(self) -> None:
        """Keep use_sim_time, but set the node's ROS clock from the step it handles, not from /clock.

        rclpy's TimeSource would give every node a second /clock subscription: one more DDS
        delivery, wakeup and Python callback per node per step (measured: processes 900-950 ->
        1095-1120 steps/s without it). In lockstep the step a node handles *is* the sim time, so
        ``set_sim_time(t_k)`` is called with the stamp of the step, and the node's clock reads
        exactly t_k while it works on step k (with /clock it could still read t_(k-1), the two
        topics arriving in no fixed order). The clock stays a ROS clock with ROS time active.
        If this rclpy has no ``_time_source`` (API change), the stock /clock subscription stays.
        """
        source = getattr(self, "_time_source", None)
        if source is not None and hasattr(source, "detach_node"):
            source.detach_node()             # drops its /clock subscription, keeps the clock's ROS time on

    def set_sim_time(self, t_ns: int) -> None:
        """Set this node's clock (use_sim_time) to the sim time of the step it now handles."""
        self.get_clock().set_ros_time_override(RosTime(nanoseconds=t_ns, clock_type=ClockType.ROS_TIME))

    def announce_ready(self, role: str, subscriptions=(), when: Optional[Callable[[], bool]] = None) -> ReadyAnnouncer:
        """Take part in the start handshake as ``role`` with these lockstep inputs (see the module
        docstring); the announcements end at the node's first ``progress`` out of startup."""
        self.ready_announcer = ReadyAnnouncer(self, role, subscriptions, when)
        return self.ready_announcer

    def progress(self, waiting_for: str, startup: bool = False) -> None:
        """Record progress; ``waiting_for`` names the peer/topic the node waits on next.

        ``startup=True`` (before the first lockstep message) gives the peers
        ``ros.startup_timeout_s`` instead of ``ros.watchdog_s``: discovery and the other
        processes' imports take seconds on a loaded machine. The first call without it (an input
        came: the run has started) ends the node's start-handshake announcements.
        """
        self._last_progress = time.monotonic()
        self._waiting_for = waiting_for
        self._in_startup = startup
        if not startup and self.ready_announcer is not None:
            self.ready_announcer.stop()

    @property
    def finished(self) -> bool:
        """True once the node has done its part of the run."""
        return self._finished

    @finished.setter
    def finished(self, value: bool) -> None:
        self._finished = bool(value)
        if self.on_change is not None:
            self.on_change()

    def fail(self, reason: str) -> None:
        self.get_logger().error(reason)
        self.failure = reason
        if self.on_change is not None:
            self.on_change()

    def _check_watchdog(self) -> None:
        if self.finished or self.failure or self.timer_mode or self.paused:
            return
        idle = time.monotonic() - self._last_progress
        key = "ros.startup_timeout_s" if self._in_startup else "ros.watchdog_s"
        limit = self.scenario[key]
        if idle > limit:
            self.fail(f"watchdog: nothing from {self._waiting_for} for {idle:.1f} s ({key} = {limit})")

    def _check_foreign(self) -> None:
        """Fail on a second publisher on any topic of the run (another run, a stray node)."""
        if self.finished or self.failure or self.timer_mode:      # timer mode: someone else's graph
            return
        problem = self._foreign.check(self.single_publisher_topics)
        if problem:
            self.fail(problem)

    def publishers_matched(self, publishers: Dict[str, object]) -> bool:
        """True when every publisher has its expected subscribers (peers + recorders)."""
        need = self.scenario["ros.expected_recorders"]
        return all(p.get_subscription_count() >= need + n for p, n in publishers.values())


def make_executor(context=None):
    """EventsExecutor (much faster for lockstep traffic here) unless SMRAC_EXECUTOR=single."""
    if os.environ.get("SMRAC_EXECUTOR", "events") == "events":
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:
            pass
    return SingleThreadedExecutor(context=context)


def spin_until(executor, done: Callable[[], bool], watched, period_s: float = 0.5,
               on_period: Optional[Callable[[], None]] = None) -> None:
    """Spin until ``done()`` is true, re-checked whenever a watched node's state changes.

    The executor spins in C++ (``spin_until_future_complete``) between changes: a per-event
    ``spin_once`` loop in Python costs more than the lockstep traffic itself. ``on_period`` runs
    every ``period_s`` (progress, child-process checks); it may raise to end the run.
    """
    future = Future()

    def check() -> None:
        if not future.done() and done():
            future.set_result(True)
    for n in watched:
        n.on_change = check
    check()
    while not future.done():
        executor.spin_until_future_complete(future, timeout_sec=period_s)
        if on_period is not None:
            on_period()
        check()


def spin_until_finished(executor, nodes, flush_s: float = 0.3, stop: Optional["StopSignals"] = None) -> Optional[str]:
    """Spin until every node is finished, one failed or a stop signal came; returns the first failure."""
    def failures():
        return [f"{n.get_name()}: {n.failure}" for n in nodes if n.failure]
    stopped = (lambda: stop.received is not None) if stop is not None else (lambda: False)
    spin_until(executor, lambda: stopped() or bool(failures()) or all(n.finished for n in nodes), nodes)
    if stopped():
        return None
    failure = failures()[0] if failures() else None
    # Finished or failed, what was published before reaches the recorder: a process that exits with
    # unacknowledged samples loses them (a failure's last steps are what its recording is for).
    end = time.monotonic() + (0.0 if failure else flush_s)   # (a failed node handles nothing more)
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    # The bound is the run's own watchdog (a repair on a loaded machine can take seconds), not a guess.
    for n in nodes:
        deadline = time.monotonic() + n.scenario["ros.watchdog_s"]
        for pub in n.publishers:
            while (not pub.wait_for_all_acked(Duration(seconds=1.0)) and time.monotonic() < deadline
                   and not stopped()):
                pass
    return failure


class StopSignals:
    """SIGINT/SIGTERM as a flag checked between spins, never an exception inside a C++ callback.

    rclpy's own handler turns Ctrl-C into a KeyboardInterrupt that can be raised inside the
    executor's C++ code and abort the process; here the signal only sets ``received`` and the
    spin loop ends at its next check (within ``spin_until``'s period).
    """

    EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

    def __init__(self) -> None:
        self.received: Optional[int] = None
        self._previous = {sig: signal.signal(sig, self._handle) for sig in self.EXIT_CODES}

    def restore(self) -> None:
        """Put back the handlers that were there before."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, _frame) -> None:
        self.received = self.received or signum

    @property
    def exit_code(self) -> int:
        return self.EXIT_CODES.get(self.received, 0)


def _wants_help(args) -> bool:
    """``-h``/``--help`` among the node's own arguments (those before or outside ``--ros-args``)."""
    from rclpy.utilities import remove_ros_args
    return any(a in ("-h", "--help") for a in remove_ros_args(sys.argv if args is None else args)[1:])


def node_help(factory, name: str) -> str:
    """The text of ``<node> --help``: what the node does (its module docstring), usage, exit status."""
    doc = (sys.modules[factory.__module__].__doc__ or "").strip()
    return (f"usage: ros2 run smrac_ros {name} [--ros-args --params-file SCENARIO.yaml] [--ros-args -p KEY:=VALUE ...]\n\n"
            f"{doc}\n\n"
            "Parameters: the scenario keys (every key of smrac_ros.scenario.SCHEMA, the manual's page 'Running it\n"
            "and the scenario keys'), read-only unless the manual says otherwise, plus use_sim_time.\n"
            "Exit status: 0 done, 2 bad parameters, 3 failure (watchdog, peer, the environment), 130 SIGINT,\n"
            "143 SIGTERM.")


def run_node(factory: Callable[[], LockstepNode], name: str, args=None) -> int:
    """The Jazzy main idiom for one node.

    Exit status: 0 done, 2 bad parameters, 3 failure (watchdog, peer, an environment ``SetupError``),
    130 SIGINT, 143 SIGTERM.
    The node loads the stack's Fast DDS profile unless one is set in the environment (see
    :mod:`smrac_ros.ros.dds_profile`).
    """
    if _wants_help(args):
        print(node_help(factory, name))
        return 0
    try:
        dds_profile = use_dds_profile()
    except DdsProfileError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    node = executor = None
    code = 0
    try:
        try:
            node = factory()
        except SetupError as exc:  # the machine's (a simulator missing, its cache unwritable), not a parameter's
            print(f"{name}: {exc}", file=sys.stderr)
            return 3
        except Exception as exc:  # ScenarioError, rclpy parameter type/range errors: all named
            print(f"{name}: invalid parameter: {exc}", file=sys.stderr)
            return 2
        node.get_logger().info(f"Fast DDS profile: {dds_profile or 'none (Fast DDS defaults)'}")
        executor = make_executor()
        executor.add_node(node)
        failure = spin_until_finished(executor, [node], stop=stop)
        if stop.received:
            code = stop.exit_code
        elif failure:
            print(failure if failure.startswith(f"{name}: ") else f"{name}: {failure}", file=sys.stderr)   # named once
            code = 3
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    finally:
        # a second signal during cleanup must not abort the process half-way
        signal.pthread_sigmask(signal.SIG_BLOCK, set(StopSignals.EXIT_CODES))
        if executor is not None:
            executor.shutdown()            # before the node: it lets go of the entities' callbacks first
        if node is not None:
            print(f"{name}: {node.memory.line()}", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
