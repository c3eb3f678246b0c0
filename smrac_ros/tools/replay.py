"""replay: republish a recorded run on its sim-time timeline, with /clock (like ``ros2 bag play --clock``).

    replay RUN.mcap [--rate X] [--topics PAT ...] [--exclude PAT ...] [--loop] [--step-on TOPIC]
                    [--wait-for TOPIC ...]

/clock is published from the recording's timeline before the messages of each stamp; a recorded
/clock is never replayed. ``--rate`` scales the timeline (2 = twice as fast); 0 replays as fast as
the subscribers accept (each stamp waits until its messages are acknowledged). ``--step-on TOPIC``
is lockstep replay for re-running a node against recorded data: the next stamp is published only
once a live node has answered the current one on TOPIC (and the first only once that node, if it
takes part in the start handshake, has said on /smrac/ready that its inputs are matched), e.g.

    controller_node --ros-args --params-file runs/latest/scenario.yaml &
    replay runs/latest/run.mcap --topics '/<system>/*' '/reference/*' --rate 0 --step-on /controller/<input>

Patterns are shell-style (fnmatch). Exit status: 0 done, 2 bad input (one line), 3 a peer went
silent, 130 SIGINT.
"""

from __future__ import annotations

import argparse
import sys
import time
from itertools import groupby

from smrac_ros.tools.mcap_run import RecordingError, check_recording, iter_raw, select_topics
from smrac_ros.errors import exits_on_setup_error, fail


def _parse(argv):
    ap = argparse.ArgumentParser(prog="replay", description=__doc__.splitlines()[0])
    ap.add_argument("run", help="recorded MCAP file")
    ap.add_argument("--rate", type=float, default=1.0, help="timeline rate factor; 0 = as fast as subscribers accept")
    ap.add_argument("--topics", nargs="+", metavar="PAT", help="replay only these topics (patterns)")
    ap.add_argument("--exclude", nargs="+", metavar="PAT", help="do not replay these topics (patterns)")
    ap.add_argument("--loop", action="store_true", help="start again at the end (until Ctrl-C)")
    ap.add_argument("--step-on", metavar="TOPIC", help="lockstep: wait for a live message on TOPIC stamped "
                                                       "like each replayed stamp before going on")
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for a peer (--step-on, acks)")
    ap.add_argument("--discovery", type=float, default=3.0, metavar="S",
                    help="wait up to S seconds for subscribers to be matched before the first message")
    ap.add_argument("--wait-for", nargs="+", metavar="TOPIC", default=[],
                    help="do not start before each TOPIC has a matched subscriber (within --timeout)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    if not args.rate >= 0.0:
        ap.error(f"--rate: must be >= 0, got {args.rate}")
    return args


def _run_topics(path) -> dict:
    """{topic: type name} of every topic of the recorded run's system (what a live node may publish)."""
    from smrac_ros.ros.system_topics import SystemTopics
    from smrac_ros.systems import system_of
    from smrac_ros.tools.mcap_run import recorded_scenario
    sc = recorded_scenario(path)
    system = system_of(sc)
    return SystemTopics.of_run(system, system.build(sc)).table()


@exits_on_setup_error("replay")
def main(argv=None) -> int:
    args = _parse(argv)
    try:
        recorded = check_recording(args.run)
    except RecordingError as exc:
        return fail("replay", exc)
    topics = [t for t in select_topics(recorded, args.topics, args.exclude) if t != "/clock"]
    if not topics:
        return fail("replay", f"no recorded topic left to replay (have {sorted(recorded)})")
    return _replay(args, recorded, topics)


class _Peer:
    """Stamps seen on the --step-on topic (raw subscription, stamp parsed from the CDR bytes)."""

    def __init__(self, node, topic, type_name, qos):
        from smrac_ros.ros.cdr import stamp_reader
        from smrac_ros.ros.recorder import _message_class
        self.latest = -1
        self._parse = stamp_reader(type_name)
        self.sub = node.create_subscription(_message_class(type_name), topic, self._on, qos, raw=True)

    def _on(self, data):
        self.latest = max(self.latest, self._parse(data))


class _Handshake:
    """The start handshake of the live node that answers on --step-on (``smrac_ros.ros.lockstep``).

    A node of ours says on /smrac/ready when each of its inputs is matched from its own side; until
    then a replayed sample can be lost to it. A node that takes no part in the handshake (no
    publisher on /smrac/ready under its name) is not waited for.
    """

    def __init__(self, node, topic):
        from std_msgs.msg import String
        from smrac_ros.ros.lockstep import READY_QOS, READY_TOPIC
        self._node, self._topic, self._ready_topic = node, topic, READY_TOPIC
        self.announced = set()           # fully qualified names of the nodes that said they are ready
        node.create_subscription(String, READY_TOPIC, self._on, READY_QOS)

    def _on(self, msg):
        from smrac_ros.ros.lockstep import parse_ready, token_node     # rclpy only once replaying (as above)
        said = parse_ready(msg.data)
        if said is not None:
            self.announced.add(token_node(said[1]))

    def ready(self) -> bool:
        """True unless the --step-on publisher takes part in the handshake and has not yet said so."""
        from smrac_ros.ros.domain import publisher_nodes

        def names(topic):
            return set(publisher_nodes(self._node.get_publishers_info_by_topic(topic)))
        waiting = names(self._topic) & names(self._ready_topic)
        return waiting <= self.announced


def _subscribers_matched(node, pubs) -> bool:
    """Some subscriber is matched, and every subscription the graph shows on these topics is."""
    return (any(p.get_subscription_count() >= 1 for p in pubs.values())
            and all(p.get_subscription_count() >= node.count_subscribers(t) for t, p in pubs.items()))


def _replay(args, recorded, topics) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from smrac_ros.ros.cdr import encode_clock
    from smrac_ros.ros.lockstep import LOCKSTEP_QOS, StopSignals, make_executor
    from smrac_ros.ros.dds_profile import DdsProfileError, use_dds_profile
    from smrac_ros.ros.recorder import _message_class

    try:
        use_dds_profile()      # the stack's Fast DDS profile, unless one is set in the environment
    except DdsProfileError as exc:
        return fail("replay", exc)
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    node = rclpy.create_node("smrac_replay")
    executor = make_executor()
    executor.add_node(node)
    pubs = {t: node.create_publisher(_message_class(recorded[t]), t, LOCKSTEP_QOS) for t in topics}
    clock_pub = node.create_publisher(Clock, "/clock", LOCKSTEP_QOS)
    peer = None
    code = 0

    def wait_until(cond, what, timeout):
        deadline = time.monotonic() + timeout
        while not cond():
            if stop.received:
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                raise TimeoutError(what)
            executor.spin_once(timeout_sec=0.005)

    try:
        if args.step_on:
            type_name = recorded.get(args.step_on) or _run_topics(args.run).get(args.step_on)
            if type_name is None:
                raise ValueError(f"--step-on: unknown type for topic {args.step_on}")
            peer = _Peer(node, args.step_on, type_name, LOCKSTEP_QOS)
            handshake = _Handshake(node, args.step_on)
            # the live node must be up, every subscription the graph shows on our topics matched, and
            # a node of ours must have said its inputs are matched, before the first stamp goes out
            wait_until(lambda: peer.sub.get_publisher_count() >= 1 and _subscribers_matched(node, pubs)
                       and handshake.ready(),
                       f"no live publisher on {args.step_on} matched to the replayed topics (and ready on "
                       "/smrac/ready, if it takes part in the start handshake)", args.timeout)
        else:
            everything = {**pubs, "/clock": clock_pub}
            unknown = [t for t in args.wait_for if t not in everything]
            if unknown:
                raise ValueError(f"--wait-for: {unknown} are not replayed topics")
            if args.wait_for:
                wait_until(lambda: all(everything[t].get_subscription_count() >= 1 for t in args.wait_for),
                           f"--wait-for: no subscriber matched on {args.wait_for} within {args.timeout} s",
                           args.timeout)
            # watching: give subscribers that are already up the time to match (a bounded wait on
            # the matched counts, not a sleep); transient-local history covers a late one further
            try:
                wait_until(lambda: _subscribers_matched(node, everything), "", args.discovery)
            except TimeoutError:
                if not args.quiet:
                    print(f"replay: no subscriber matched after {args.discovery} s; replaying anyway", flush=True)
        first_pass = True
        while first_pass or args.loop:
            first_pass = False
            t0 = None
            wall0 = time.monotonic()
            last_print = 0.0
            count = 0
            for t_ns, group in groupby(iter_raw(args.run, topics), key=lambda m: m[0]):
                if stop.received:
                    raise KeyboardInterrupt
                t0 = t_ns if t0 is None else t0
                if args.rate > 0:
                    due = wall0 + (t_ns - t0) * 1e-9 / args.rate
                    while time.monotonic() < due:
                        if stop.received:
                            raise KeyboardInterrupt
                        executor.spin_once(timeout_sec=min(0.05, max(due - time.monotonic(), 0.0)))
                clock_pub.publish(encode_clock(t_ns))
                used = []
                for _, topic, data in group:
                    pubs[topic].publish(data)
                    used.append(topic)
                    count += 1
                if peer is not None:
                    wait_until(lambda: peer.latest >= t_ns,
                               f"{args.step_on}: no answer stamped {t_ns} ns within {args.timeout} s", args.timeout)
                elif args.rate == 0:
                    for topic in set(used):
                        if not pubs[topic].wait_for_all_acked(Duration(seconds=args.timeout)):
                            raise TimeoutError(f"{topic}: subscribers did not acknowledge within {args.timeout} s")
                now = time.monotonic()
                if not args.quiet and now - last_print > 1.0:
                    print(f"replay: sim {t_ns * 1e-9:9.3f} s  ({count / max(now - wall0, 1e-9):8.0f} msgs/s)",
                          flush=True)
                    last_print = now
            if not args.quiet:
                print(f"replay: {count} messages of {len(topics)} topics replayed", flush=True)
        end = time.monotonic() + 0.3                 # let reliable writers deliver the last messages
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
    except KeyboardInterrupt:
        code = stop.exit_code or 130
    except TimeoutError as exc:
        code = fail("replay", exc, 3)
    except (ValueError, RecordingError) as exc:
        code = fail("replay", exc)
    finally:
        executor.shutdown()                # before the node: it lets go of the entities' callbacks first
        node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    return code


if __name__ == "__main__":
    sys.exit(main())
