"""run_all: the scenario end to end on the ROS 2 node stack, recorded to MCAP, with the report.

    run_all [--config FILE] [--output DIR] [--in-process] [-p [node.]key:=value ...]
            [--no-report] [--dds-profile FILE|none]

Starts plant_node, reference_node and controller_node as separate processes (or, with
--in-process, on one executor in this process), records every topic to DIR/run.mcap, and writes
the report (figures, metrics.md, summary.json). A node that fails stops the run: the others are
stopped, the MCAP is finalized, and the exit status is non-zero with a message naming the node.

DDS domain: ``ROS_DOMAIN_ID`` if set (refused when another run of ours holds it), else one that no
other run on this machine holds (``smrac_ros.ros.domain``). A second publisher on any topic of the
run (another run, a stray node) stops it with a message naming the topic, the nodes and the domain.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from smrac_ros.scenario import Scenario, ScenarioError, parse_overrides, shipped_config
from smrac_ros.tools.output import OutputError, prepare_output_dir
from smrac_ros.errors import exits_on_setup_error, fail

NODES = ("plant_node", "reference_node", "controller_node")
DEFAULT_OUTPUT = "runs/latest"


@exits_on_setup_error("run_all")
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="run_all", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=shipped_config("paper_disturbed.yaml"),
                    help="scenario YAML (default: the shipped paper_disturbed.yaml)")
    ap.add_argument("--params-file", dest="fragments", action="append", default=[], metavar="FRAGMENT",
                    help="a parameters file layered over --config, key by key, as ROS layers several --params-file "
                         "(e.g. config/sensors_flight_grade.yaml); repeatable, later ones win")
    ap.add_argument("--output", default=None, help="output directory (default: runs/latest)")
    ap.add_argument("--in-process", action="store_true", help="all nodes on one executor in this process")
    ap.add_argument("-p", dest="overrides", action="append", default=[], help="key:=value (ROS -p syntax)")
    ap.add_argument("--no-report", action="store_true", help="skip the figures and metrics")
    ap.add_argument("--real-time", nargs="?", type=float, const=1.0, default=None, metavar="FACTOR",
                    help="pace the stack against the wall clock at FACTOR x real time (default 1): the plant runs "
                         "free, the controller and the reference act on timers on its /clock (to watch live in rqt "
                         "or Foxglove; not deterministic, no lockstep report)")
    ap.add_argument("--dds-profile", metavar="FILE", default=None,
                    help="Fast DDS XML profile of every process of the run, or 'none' for Fast DDS's defaults "
                         "(default: a profile already in place, i.e. $FASTRTPS_DEFAULT_PROFILES_FILE or "
                         "./DEFAULT_FASTRTPS_PROFILES.xml, else the shipped config/fastdds_lockstep.xml)")
    args = ap.parse_args(argv)
    # Everything is checked before any node starts.
    try:
        overrides = parse_overrides(args.overrides)
        if args.real_time is not None:
            if not args.real_time > 0:
                return fail("run_all", f"--real-time: the factor must be > 0, got {args.real_time}")
            overrides.update({"plant.real_time_factor": args.real_time, "controller.mode": "timer",
                              "reference.mode": "timer"})
        sc = Scenario.from_files([args.config] + args.fragments, overrides)
        from smrac_ros.ros.system_topics import SystemTopics
        from smrac_ros.systems import system_of
        system = system_of(sc)
        # the system's cross-field checks (limits, the reference's fit) before any node starts; its topics
        topics = SystemTopics.of_run(system, system.build(sc))
    except ScenarioError as exc:
        return fail("run_all", f"invalid scenario: {exc}")
    from smrac_ros.ros.dds_profile import DdsProfileError, use_dds_profile
    try:
        # before rclpy.init (Fast DDS reads it then); the node processes inherit it
        dds_profile = use_dds_profile(args.dds_profile)
    except DdsProfileError as exc:
        return fail("run_all", exc)
    from smrac_ros.ros.domain import DomainInUse, lease_domain
    try:
        lease = lease_domain()
    except DomainInUse as exc:
        return fail("run_all", exc)
    try:
        return _main(args, sc, topics, dds_profile, lease)
    finally:
        lease.release()


def _main(args, sc, topics, dds_profile, lease) -> int:
    try:
        out = prepare_output_dir(args.output or DEFAULT_OUTPUT, create_parents=args.output is None)
    except OutputError as exc:
        return fail("run_all", exc)
    print(f"run_all: Fast DDS profile: {dds_profile or 'none (Fast DDS defaults)'}", flush=True)
    print(f"run_all: DDS domain {lease.domain}" + (" (free domain picked: ROS_DOMAIN_ID unset)" if lease.chosen
                                                   else " (ROS_DOMAIN_ID)"), flush=True)
    # every publisher waits for our recorder as well as for its peers
    sc = Scenario.from_flat(sc.values, {"ros.expected_recorders": 1})
    params_file = out / "scenario.yaml"
    paced = sc["plant.real_time_factor"] > 0
    # paced: the timer-mode nodes take sim time from the plant's /clock (lockstep nodes force it anyway)
    params_file.write_text(sc.to_ros_yaml(use_sim_time=True if paced else None))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    mcap_path = out / "run.mcap"
    code, failure = _run(sc, topics, params_file, mcap_path, args.in_process, dds_profile)
    if failure:
        print(f"run_all: {failure}", file=sys.stderr)
    print(f"run_all: recording {mcap_path}")
    if code == 0 and paced:
        print("run_all: paced run (--real-time): not lockstep, so no offline report; open run.mcap in Foxglove "
              "(config/foxglove_layout.json)")
    elif code == 0 and not args.no_report:
        _report(sc, mcap_path, out)
    return code


def _node_command(name: str) -> list:
    """How to start a node: the installed executable beside this one in a colcon install
    (``lib/smrac_ros/<node>``, what ``ros2 run`` starts), else this Python with ``-m``."""
    here = Path(sys.argv[0]).resolve()
    if here.parent.name == "smrac_ros" and here.parent.parent.name == "lib":
        exe = here.parent / name
        if exe.is_file() and os.access(exe, os.X_OK):
            return [str(exe)]
    return [sys.executable, "-m", f"smrac_ros.nodes.{name}"]


def _last_error_line(log: Path) -> str:
    """The last line of a node's log that is not its memory report."""
    try:
        lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip() and ": memory: " not in ln]
    except OSError:
        return ""
    return lines[-1].strip() if lines else ""


def _memory_reports(log_dir: Path) -> dict:
    """{node: memory summary} parsed from the nodes' logs."""
    out = {}
    for name in NODES:
        try:
            for ln in (log_dir / f"{name}.log").read_text(errors="replace").splitlines():
                if ln.startswith(f"{name}: memory: "):
                    out[name] = json.loads(ln.split("memory: ", 1)[1])
        except (OSError, ValueError):
            pass
    return out


def _clean_shared_memory(killed, before: set, owned: set) -> None:
    """Remove the Fast DDS shared-memory files of this run (``owned``: seen mapped by its processes)
    that nobody removed (see ``shm``)."""
    from smrac_ros.ros.shm import remove_stale
    stale = remove_stale(before, owned)
    if stale:
        why = f"{', '.join(killed)} killed by a signal; " if killed else ""
        print(f"run_all: {why}removed {len(stale)} stale Fast DDS shared-memory file(s) of this run",
              file=sys.stderr)


def _run(sc, topics, params_file, mcap_path, in_process, dds_profile=None):
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from smrac_ros.ros.domain import ForeignPublishers
    from smrac_ros.ros.lockstep import FOREIGN_CHECK_S, StopSignals, make_executor, scenario_overrides, spin_until
    from smrac_ros.ros.memory import RssMonitor
    from smrac_ros.ros.recorder import RecorderNode
    from smrac_ros.ros.shm import fastdds_files, mapped_by

    log_dir = mcap_path.parent / "logs"
    shm_before = fastdds_files()
    shm_owned: set = set()          # the files this run's processes map (sampled once a second)
    memory = RssMonitor()
    run_info = {"mode": "in-process" if in_process else "processes", "steps": sc.steps + 1,
                "dds_profile": dds_profile or None, "ros_domain_id": int(os.environ["ROS_DOMAIN_ID"])}
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    paced = sc["plant.real_time_factor"] > 0
    # the topics follow the system's labels (``topics``: smrac_ros.ros.system_topics.SystemTopics)
    single_publisher = topics.single_publisher_topics()
    recorder = RecorderNode(mcap_path, sc.steps, {"scenario": sc.to_ros_yaml()}, topics.table(),
                            dt_ns=0 if paced else sc.dt_ns, paced=paced)
    executor = make_executor()
    executor.add_node(recorder)
    procs = {}

    def sample_shm() -> None:
        """Note the Fast DDS files this process and the live nodes map (the run's own)."""
        shm_owned.update(mapped_by([os.getpid(), *(p.pid for p in procs.values())]))
    nodes = []
    code, failure = 0, None
    total = sc.steps + 1
    t_start = time.monotonic()
    try:
        if in_process:
            from smrac_ros.nodes.controller_node import ControllerNode
            from smrac_ros.nodes.plant_node import PlantNode
            from smrac_ros.nodes.reference_node import ReferenceNode
            ov = scenario_overrides(sc)
            nodes = [cls(parameter_overrides=ov) for cls in (ReferenceNode, ControllerNode, PlantNode)]
            for n in nodes:
                executor.add_node(n)
        else:
            log_dir.mkdir(exist_ok=True)
            for name in NODES:
                # stderr to a file, never a pipe: a chatty node must not block on a full pipe
                with open(log_dir / f"{name}.log", "w") as log:
                    procs[name] = subprocess.Popen(
                        _node_command(name) + ["--ros-args", "--params-file", str(params_file)],
                        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
                print(f"run_all: started {name} (pid {procs[name].pid}) from {procs[name].args[0]}, "
                      f"log {log_dir / (name + '.log')}", flush=True)
            run_info["pids"] = {name: p.pid for name, p in procs.items()}
        state = {"last_print": 0.0, "all_exited_at": None, "received": 0, "last_foreign_check": 0.0}
        foreign = ForeignPublishers(recorder)

        def on_period() -> None:
            memory.sample()
            if stop.received:
                raise KeyboardInterrupt
            if time.monotonic() - state["last_foreign_check"] >= FOREIGN_CHECK_S:
                state["last_foreign_check"] = time.monotonic()
                problem = foreign.check(single_publisher)
                if problem:
                    raise RuntimeError(problem)
            for n in nodes:
                if n.failure:
                    raise RuntimeError(f"{n.get_name()} failed: {n.failure}")
            for name, p in procs.items():
                rc = p.poll()
                # status 0: the node has done its part (the reference finishes before the last
                # command is recorded); anything else is a failure of that node
                if rc not in (None, 0):
                    err = _last_error_line(log_dir / f"{name}.log")
                    raise RuntimeError(f"{name} exited with status {rc} before the run ended"
                                       + (f": {err}" if err else ""))
            now = time.monotonic()
            if procs and all(p.poll() == 0 for p in procs.values()) and not recorder.complete:
                # every node is done (each waited for its samples to be acknowledged): once 2 s of
                # spinning bring no new message, the recording is short
                received = sum(recorder.counts.values())
                if state["all_exited_at"] is None or received != state["received"]:
                    state["all_exited_at"], state["received"] = now, received
                if now - state["all_exited_at"] > 2.0:
                    raise RuntimeError("every node finished but the recording is incomplete "
                                       f"({recorder.steps_recorded} of {total} steps)")
            if now - state["last_print"] > 1.0:
                sample_shm()
                done = recorder.counts["/controller/diagnostics"]
                if recorder.first_wall is None:
                    print(f"run_all: waiting for the nodes (discovery, {now - t_start:.0f} s)", flush=True)
                else:
                    rate = done / max(now - recorder.first_wall, 1e-9)      # stepping only
                    print(f"run_all: sim {done * sc.dt_ns * 1e-9:7.2f} / {sc['scenario.duration']:.2f} s  "
                          f"({rate:7.0f} steps/s)", flush=True)
                state["last_print"] = now

        spin_until(executor, lambda: recorder.complete or stop.received or any(n.failure for n in nodes),
                   [recorder, *nodes],
                   period_s=0.25, on_period=on_period)
        on_period()                      # a failure that ended the spin is raised here
        gaps = {t: n for t, n in recorder.gaps.items() if n}
        if gaps:
            raise RuntimeError(f"the recording lost messages (gaps per topic: {gaps})")
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        elapsed = time.monotonic() - t_start
        stepping = max(recorder.last_wall - recorder.first_wall, 1e-9)
        print(f"run_all: {total} steps in {stepping:.2f} s of stepping ({total / stepping:.0f} steps/s); "
              f"{elapsed:.2f} s with startup and discovery")
        run_info.update(stepping_s=round(stepping, 3), steps_per_s=round(total / stepping, 1),
                        wall_s=round(elapsed, 3))
    except KeyboardInterrupt:
        code = stop.exit_code or 130
        failure = "interrupted " + ("before the first step (during discovery)" if recorder.phase == "discovery"
                                    else f"while stepping ({recorder.steps_recorded} of {total} steps on file)")
    except RuntimeError as exc:
        code, failure = 1, str(exc)
        _drain(executor, recorder)           # the steps up to a failure are what its recording is for
    finally:
        sample_shm()                 # the nodes still alive, and this process
        # a node that has done its part exits by itself after its flush: give it the time, then SIGINT
        grace = time.monotonic() + (3.0 if code == 0 else 0.0)
        while any(p.poll() is None for p in procs.values()) and time.monotonic() < grace:
            executor.spin_once(timeout_sec=0.05)
        for name, p in procs.items():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for name, p in procs.items():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        # how the run ended, in run.json and as the recording's last metadata (report reads it)
        run_info.update(phase=recorder.phase, exit_status=code)
        recorder.close({"phase": recorder.phase, "exit_status": code,
                        "steps_recorded": recorder.steps_recorded, "steps": total})
        # The executor first: it lets go of every entity's callbacks, and only then are they destroyed.
        # The other way round, the EventsExecutor can touch a destroyed event handler (seen here: a
        # segmentation fault in shutdown() after a node was killed; rclpy issue 1644 is of this kind).
        executor.shutdown()
        for n in nodes:
            n.destroy_node()
        recorder.destroy_node()
        del executor                 # the executor keeps the DDS participant (and its mappings) alive
        rclpy.try_shutdown()
        stop.restore()
        # always: a killed node cannot remove its files, and Fast DDS itself sometimes leaves a
        # port semaphore behind when several processes close a port at once
        killed = [name for name, p in procs.items() if p.returncode is not None and p.returncode < 0]
        _clean_shared_memory(killed, shm_before, shm_owned)
        run_info["memory"] = {"run_all" + (" (all nodes)" if in_process else " (recorder)"): memory.summary(),
                              **_memory_reports(log_dir)}
        (mcap_path.parent / "run.json").write_text(json.dumps(run_info, indent=2))
    return code, failure


def _drain(executor, recorder) -> None:
    """Spin until a few spins bring the recorder nothing new: it takes the samples its readers already
    hold (a node that failed waited for their acknowledgement before it exited)."""
    seen = -1
    while seen != sum(recorder.counts.values()):
        seen = sum(recorder.counts.values())
        for _ in range(5):
            executor.spin_once(timeout_sec=0.05)


def _report(sc, mcap_path, out):
    """The offline report of the recording just made (what ``report RUN.mcap`` gives)."""
    from smrac_ros.systems.report import show
    from smrac_ros.tools.report import report_recordings
    system, summary = report_recordings([mcap_path], [sc["scenario.name"]], out)
    show(system, summary, "run_all", out)


if __name__ == "__main__":
    sys.exit(main())
