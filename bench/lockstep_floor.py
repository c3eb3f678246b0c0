"""The transport floor: our lockstep message pattern on rclpy with no math.

Same topics, types, sizes, QoS, Fast DDS profile, executor and wire codecs (serialized bytes
published and taken raw, smrac_ros.ros.cdr) as the node stack; the plant role integrates nothing,
the reference role samples nothing, the controller role computes nothing, and the recorder role
subscribes (raw) to every topic without writing a file. What is left is what rclpy and Fast DDS
cost for one lockstep step.

    python bench/lockstep_floor.py --steps 2000                 # four processes (the default)
    python bench/lockstep_floor.py --steps 2000 --in-process    # one executor
    python bench/lockstep_floor.py --steps 2000 --work-us 100   # + 100 us of busy work per step
                                                                # in the plant and controller roles
    python bench/lockstep_floor.py --steps 2000 --dds-profile none   # Fast DDS's defaults

Prints one JSON line: steps, stepping seconds, steps/s, the peak RSS of every process and the
Fast DDS profile (chosen as run_all chooses it: smrac_ros.ros.dds_profile).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

ROLES = ("recorder", "reference", "controller", "plant")
WORK_S = float(os.environ.get("SMRAC_FLOOR_WORK_US", "0")) * 1e-6     # set by --work-us


def _work() -> None:
    """Stand-in for the math: spin WORK_S of wall time (a sensitivity check of the floor)."""
    end = time.perf_counter() + WORK_S
    while time.perf_counter() < end:
        pass
DT_NS = 10_000_000


def _make_role(role: str, steps: int, context=None):
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray
    from rclpy.node import Node

    from smrac_ros.ros.cdr import decode_stamp, decode_vector3_stamped, encode_clock
    from smrac_ros.ros.lockstep import LOCKSTEP_QOS as Q
    from smrac_ros.ros.system_topics import SystemTopics
    from smrac_ros.scenario import Scenario, shipped_config
    from smrac_ros.systems import system_of
    sc0 = Scenario.from_yaml(shipped_config("paper_disturbed.yaml"))
    topics = SystemTopics.of_run(system_of(sc0), system_of(sc0).build(sc0))      # the aircraft's
    TOPICS, WIRE = topics.table(), topics.codecs()

    class Role(Node):
        def __init__(self):
            super().__init__(f"floor_{role}", context=context)
            self.done = False
            self.first = self.last = None
            self.pubs = {}

        def pub(self, topic, cls):
            self.pubs[topic] = self.create_publisher(cls, topic, Q)
            return self.pubs[topic]

        def ready(self):
            return all(p.get_subscription_count() >= 1 for p in self.pubs.values())

    node = Role()
    zeros3 = (0.0, 0.0, 0.0)
    STATE, REFERENCE, ESTIMATES, DIAGNOSTICS = (len(WIRE[t].layout) - 1 for t in (
        "/aircraft/state", "/reference/state", "/controller/estimates", "/controller/diagnostics"))

    def zeros(n):
        return [0.0] * n
    if role == "plant":
        pc, pa, pr, pd, ps = (node.pub("/clock", Clock), node.pub("/aircraft/attitude", Vector3Stamped),
                              node.pub("/aircraft/body_rates", Vector3Stamped),
                              node.pub("/aircraft/air_data", Vector3Stamped), node.pub("/aircraft/state", Float64MultiArray))
        node.k = 0

        def publish_step():
            t = node.k * DT_NS
            pc.publish(encode_clock(t))
            pa.publish(WIRE["/aircraft/attitude"].encode(t, *zeros3))
            pr.publish(WIRE["/aircraft/body_rates"].encode(t, *zeros3))
            pd.publish(WIRE["/aircraft/air_data"].encode(t, *zeros3))
            ps.publish(WIRE["/aircraft/state"].encode(t, zeros(STATE)))

        def on_surfaces(data):
            if decode_vector3_stamped(data)[0] != node.k * DT_NS or node.done:
                return
            if node.k >= steps:
                node.last = time.monotonic()
                node.done = True
                return
            node.k += 1
            if WORK_S:
                _work()
            publish_step()
        node.create_subscription(Vector3Stamped, "/controller/surfaces", on_surfaces, Q, raw=True)
        node.start = lambda: (setattr(node, "first", time.monotonic()), publish_step())
        # start only when the whole graph is up, as the stack's plant does (its recorder handshake):
        # otherwise the stepping time would include discovery
        subs_needed = {t: 1 for t in TOPICS}
        subs_needed.update({"/clock": 2, "/aircraft/state": 2, "/reference/state": 2, "/controller/surfaces": 2})
        node.ready = lambda: (all(p.get_subscription_count() >= subs_needed[t] for t, p in node.pubs.items())
                              and all(node.count_publishers(t) >= 1 and node.count_subscribers(t) >= n
                                      for t, n in subs_needed.items()))
    elif role == "reference":
        pa, pr, pc_, ps = (node.pub("/reference/attitude", Vector3Stamped), node.pub("/reference/body_rates", Vector3Stamped),
                           node.pub("/reference/body_accel", Vector3Stamped), node.pub("/reference/state", Float64MultiArray))

        def on_clock(data):
            t = decode_stamp(data)
            pa.publish(WIRE["/reference/attitude"].encode(t, *zeros3))
            pr.publish(WIRE["/reference/body_rates"].encode(t, *zeros3))
            pc_.publish(WIRE["/reference/body_accel"].encode(t, *zeros3))
            ps.publish(WIRE["/reference/state"].encode(t, zeros(REFERENCE)))
            node.done = t >= steps * DT_NS
        node.create_subscription(Clock, "/clock", on_clock, Q, raw=True)
    elif role == "controller":
        pu, pe, pg = (node.pub("/controller/surfaces", Vector3Stamped), node.pub("/controller/estimates", Float64MultiArray),
                      node.pub("/controller/diagnostics", Float64MultiArray))
        have = {}

        def on(kind, data):
            t, _ = WIRE[kind].decode(data)              # validated on receipt, as the stack does
            have[kind] = t
            if have.get("/aircraft/state") == have.get("/reference/state") == t:
                if WORK_S:
                    _work()
                pu.publish(WIRE["/controller/surfaces"].encode(t, *zeros3))
                pe.publish(WIRE["/controller/estimates"].encode(t, zeros(ESTIMATES)))
                pg.publish(WIRE["/controller/diagnostics"].encode(t, zeros(DIAGNOSTICS)))
                node.done = t >= steps * DT_NS
        for topic in ("/aircraft/state", "/reference/state"):
            node.create_subscription(Float64MultiArray, topic, lambda d, topic=topic: on(topic, d), Q, raw=True)
    else:
        from smrac_ros.ros.recorder import _message_class
        node.count = 0
        for topic, type_name in TOPICS.items():
            node.create_subscription(_message_class(type_name), topic,
                                     lambda data: setattr(node, "count", node.count + 1), Q, raw=True)
        node.expected = 12 * (steps + 1)
        node.ready = lambda: all(s.get_publisher_count() >= 1 for s in node.subscriptions)
    return node


def _spin_until(ex, cond, timeout_s=600.0):
    """Spin in C++ (as the stack does) in 20 ms slices until ``cond()``; False on timeout."""
    from rclpy.task import Future
    never = Future()
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        ex.spin_until_future_complete(never, timeout_sec=0.02)
    return True


def run_role(role: str, steps: int) -> None:
    import rclpy
    from smrac_ros.ros.lockstep import make_executor
    rclpy.init()
    node = _make_role(role, steps)
    ex = make_executor()
    ex.add_node(node)
    limit = 60.0 + steps / 100.0             # a role never outlives a failed run for long
    if not _spin_until(ex, node.ready, limit):
        raise SystemExit(f"floor {role}: peers not matched within {limit:.0f} s")
    if role == "plant":
        node.start()
    if role == "recorder":
        # no flow control here: a recorder that falls > 100 messages behind loses some; stop when idle
        last = [node.count, time.monotonic()]

        def finished():
            if node.count != last[0]:
                last[:] = [node.count, time.monotonic()]
            return node.count >= node.expected or time.monotonic() - last[1] > 3.0
        _spin_until(ex, finished, limit)
    elif not _spin_until(ex, lambda: node.done, limit):
        raise SystemExit(f"floor {role}: run not finished within {limit:.0f} s")
    if role == "plant":
        print(json.dumps({"stepping_s": node.last - node.first}), flush=True)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.02)
    node.destroy_node()
    rclpy.try_shutdown()


def run_in_process(steps: int) -> dict:
    import rclpy
    from smrac_ros.ros.lockstep import make_executor
    rclpy.init()
    nodes = [_make_role(r, steps) for r in ROLES]
    ex = make_executor()
    for n in nodes:
        ex.add_node(n)
    _spin_until(ex, lambda: all(n.ready() for n in nodes))
    plant, recorder = nodes[3], nodes[0]
    plant.start()
    _spin_until(ex, lambda: plant.done and recorder.count >= recorder.expected, timeout_s=120)
    stepping = plant.last - plant.first
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown()
    return {"mode": "in-process", "steps": steps + 1, "stepping_s": stepping, "steps_per_s": (steps + 1) / stepping,
            "peak_rss_mb": {"all": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}


def run_processes(steps: int) -> dict:
    procs = {r: subprocess.Popen([sys.executable, __file__, "--role", r, "--steps", str(steps)],
                                 stdout=subprocess.PIPE, text=True) for r in ROLES}
    peak, out, cpu, failed = {}, {}, {}, []
    try:
        for r, p in procs.items():
            _, status, usage = os.wait4(p.pid, 0)           # reap ourselves: rusage per child
            p.returncode = os.waitstatus_to_exitcode(status)
            peak[r] = usage.ru_maxrss / 1024
            cpu[r] = round(usage.ru_utime + usage.ru_stime, 2)
            out[r] = p.stdout.read()
            if p.returncode != 0:
                failed.append(f"{r} ({p.returncode})")
    finally:
        for p in procs.values():                    # never leave a role behind (ours, by PID)
            if p.returncode is None:
                p.kill()
                p.wait()
    if failed:
        raise SystemExit(f"floor roles failed: {', '.join(failed)}")
    stepping = json.loads(out["plant"].strip().splitlines()[-1])["stepping_s"]
    return {"mode": "processes", "steps": steps + 1, "stepping_s": stepping, "steps_per_s": (steps + 1) / stepping,
            "peak_rss_mb": peak, "cpu_s": cpu}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--in-process", action="store_true")
    ap.add_argument("--work-us", type=float, default=0.0,
                    help="busy work per step in the plant and controller roles (default 0: the bare floor)")
    ap.add_argument("--dds-profile", metavar="FILE", default=None,
                    help="Fast DDS XML profile, or 'none' (default: as run_all, the shipped lockstep profile)")
    ap.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not a.role:                                    # the roles read it from their environment
        global WORK_S
        WORK_S = a.work_us * 1e-6
        os.environ["SMRAC_FLOOR_WORK_US"] = str(a.work_us)
    if a.role:                                        # the profile came with the environment
        run_role(a.role, a.steps)
        return 0
    from smrac_ros.ros.dds_profile import use_dds_profile
    profile = use_dds_profile(a.dds_profile)           # the roles inherit it
    result = run_in_process(a.steps) if a.in_process else run_processes(a.steps)
    print(json.dumps(dict(result, dds_profile=profile or None)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
