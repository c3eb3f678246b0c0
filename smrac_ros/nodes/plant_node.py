"""plant_node: the simulated plant of the scenario's system and the only clock master.

For a system named N (``smrac_ros.systems``: a shipped system or a plug-in), with the
topics of ``smrac_ros.ros.system_topics``: publishes /clock and /N/{state, truth, attitude,
body_rates, ...} for step k, then waits for the command (/controller/<input>) stamped t_k; on it,
publishes /clock(t_k+1), integrates to t_k+1 and publishes the plant's topics of step k+1. /N/state
and the Vector3Stamped topics carry what the system's sensors measure (the ``sensors.*`` keys:
noise, bias, latency; the truth itself without), /N/truth the true state, which
records and metrics are taken on.

With ``plant.real_time_factor`` > 0 (``run_all --real-time``) it runs free instead: a wall-clock
timer paces the steps at that multiple of real time, each step publishes /clock(t_k) and the
plant's topics and then integrates with the latest command (best-effort, from anyone; the
reference's trim input, where its sample has one, until the first arrives). The controller and the
reference then run in timer mode on that /clock.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String, UInt64

from smrac_ros.ros import diagnostics
from smrac_ros.ros.cdr import CdrError, decode_vector3_stamped, encode_clock
from smrac_ros.ros.lockstep import (LATEST_QOS, LOCKSTEP_QOS, READY_QOS, READY_TOPIC, LockstepNode, parse_ready,
                                    run_node)
from smrac_ros.ros.system_topics import SystemTopics
from smrac_ros.systems import PlantFailure, system_of
from smrac_ros.systems.loop import TruthSensors


RECORDER_WINDOW = 50        # steps; below the depth (100) of every topic's reliable history


class PlantNode(LockstepNode):
    """Clock master: step k -> k+1 only after the command stamped t_k."""

    def __init__(self, **kw) -> None:
        super().__init__("plant_node", **kw)
        self.dt = self.dt_ns * 1e-9
        q = LOCKSTEP_QOS
        self.pub_clock = self.create_publisher(Clock, "/clock", q)
        self._setup_system()
        self.free_factor = self.scenario["plant.real_time_factor"]
        self._free_timer = None                 # paced mode's stepping timer, made at the start
        if self.free_factor > 0:
            self._latest_u = self._initial_command()        # until a command arrives
            self._command_sub = self.create_subscription(self.command_type, self.command_topic, self._take_latest,
                                                         LATEST_QOS, raw=True)
        else:
            self._command_sub = self.create_subscription(self.command_type, self.command_topic, self._on_command, q,
                                                         raw=True)
        self.k = 0
        self.started = False
        # the start handshake (smrac_ros.ros.lockstep): the tokens of the peers that said they are matched
        self.ready = {"reference": set(), "controller": set(), "recorder": set()}
        self.create_subscription(String, READY_TOPIC, self._on_ready, READY_QOS)
        # Flow control: stay at most RECORDER_WINDOW steps ahead of the slowest recorder, so a
        # recorder that lags never loses a message off the publishers' depth-100 history.
        self.recorded_through = -1
        self.create_subscription(UInt64, "/smrac/recorder_progress", self._on_recorder_progress, q)
        self._held = False
        # publishers and the peers they need before step 0 (plus the recorders)
        self._needs = {"clock": (self.pub_clock, 1), "state": (self.pub_state, 1)}
        self.progress("controller_node and reference_node (discovery)", startup=True)
        self._start_timer = self.create_timer(0.02, self._try_start, clock=self._wall)

    def _setup_system(self) -> None:
        """The system's run objects (``System.build``) and the plant's topics (``pub_state``: the controller's input)."""
        self.system = system_of(self.scenario)
        self.objects = self.system.build(self.scenario)
        self.plant = self.objects.plant
        self.sensors = self.objects.sensors if self.objects.sensors is not None else TruthSensors
        self.topics = t = SystemTopics.of_run(self.system, self.objects)
        self.single_publisher_topics = t.single_publisher_topics()
        codecs = t.codecs()
        q = LOCKSTEP_QOS
        self.command_topic = t.command
        self.command_type = Vector3Stamped if t.vectors else Float64MultiArray
        self._command_codec = codecs[t.command]
        self.pub_state = self.create_publisher(Float64MultiArray, t.state, q)
        self.pub_truth = self.create_publisher(Float64MultiArray, t.truth, q)
        self._state_codec, self._truth_codec = codecs[t.state], codecs[t.truth]
        # serialized bytes both ways (smrac_ros.ros.cdr): the message objects cost more than DDS
        self._vectors = [(self.create_publisher(Vector3Stamped, name, q), codecs[name]) for name, _ in t.state_vectors]
        self.x = np.array(self.objects.x0, dtype=float)

    def _initial_command(self) -> list:
        """Paced mode's command before the first arrives: the reference's trim input, else zeros."""
        trim = getattr(self.objects.reference.sample(0.0), "u_r", None)
        return list(trim) if trim is not None else [0.0] * len(self.system.input_labels)

    def _decode_command(self, data: bytes):
        """(t_ns, u) of a command message (``CdrError`` when malformed)."""
        if self.topics.vectors:
            t_ns, _frame, u = decode_vector3_stamped(data)
            return t_ns, u
        return self._command_codec.decode(data)

    def _stepped(self, x) -> None:
        """What the plant's step returned: sigma, omega at t_k+1 (a non-finite state fails the run)."""
        self.x = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(self.x)):
            t_end = (self.k + 1) * self.dt_ns * 1e-9
            raise PlantFailure(f"{self.system.name}: the state is not finite at t = {t_end:.6g} s: {self.x.tolist()}")

    def _last_command(self, u) -> None:
        """The command stamped at the end of the run: the actuators take it (no step follows)."""
        last = getattr(self.plant, "last_command", None)
        if last is not None:
            last(np.asarray(u, dtype=float), self.dt)

    def diagnostic_report(self) -> diagnostics.Report:
        return diagnostics.plant_report(self.system, self.plant, self.x, self.k * self.dt_ns * 1e-9, self.k, self._held)

    def _on_ready(self, msg) -> None:
        said = parse_ready(msg.data)
        if said is not None and said[0] in self.ready:
            self.ready[said[0]].add(said[1])

    @property
    def recorders_ready(self) -> int:
        """How many recorders said every writer is matched to them."""
        return len(self.ready["recorder"])

    def _peers_not_ready(self) -> list:
        """The lockstep peers that have not yet said their inputs are matched (timer-mode ones never do)."""
        lockstep = [role for role, key in (("reference", "reference.mode"), ("controller", "controller.mode"))
                    if self.scenario[key] == "lockstep"]
        return [f"{role}_node ({READY_TOPIC})" for role in lockstep if not self.ready[role]]

    def _recorders_behind(self) -> bool:
        """True when step k would run more than RECORDER_WINDOW steps ahead of the recorder.

        Follows the progress reports on /smrac/recorder_progress (run_all's one recorder; with
        several, the most advanced report is followed).
        """
        if self.scenario["ros.expected_recorders"] == 0:
            return False
        return self.k - self.recorded_through > RECORDER_WINDOW

    def _on_recorder_progress(self, msg) -> None:
        self.recorded_through = max(self.recorded_through, int(msg.data))
        if self._held and not self._recorders_behind():
            self._held = False
            self._publish_step()

    def _try_start(self) -> None:
        if self.started:
            return
        recorders = self.scenario["ros.expected_recorders"]
        missing = []
        if self.count_publishers(self.command_topic) < 1:
            missing.append(f"controller_node ({self.command_topic})")
        if self.count_publishers("/reference/state") < 1:
            missing.append("reference_node (/reference/state)")
        if not self.publishers_matched(self._needs):
            missing.append(f"subscribers of /clock and {self.topics.state}")
        if self._command_sub.get_publisher_count() < 1:
            missing.append(f"{self.command_topic} matched to this node")
        missing += self._peers_not_ready()
        if self.recorders_ready < recorders:
            missing.append(f"{recorders} recorder(s) on {READY_TOPIC} (ros.expected_recorders)")
        if missing:
            self._waiting_for = ", ".join(missing)     # named by the startup watchdog if it fires
            return
        self.started = True
        self._start_timer.cancel()
        if self.free_factor > 0:
            self._free_timer = self.create_timer(self.dt / self.free_factor, self._free_step, clock=self._wall)
            return
        self._publish_step()

    # -- free running (plant.real_time_factor > 0) ---------------------------------------------
    def _take_latest(self, data: bytes) -> None:
        try:
            _t, u = self._decode_command(data)
        except CdrError as exc:
            self.get_logger().error(f"{self.command_topic}: refused: {exc}", throttle_duration_sec=1.0)
            return
        if all(map(math.isfinite, u)):
            self._latest_u = list(u)

    def _free_step(self) -> None:
        """One paced step: publish step k, then integrate to t_k+1 with the latest command."""
        self._publish_step()
        if self.k >= self.steps:
            self._last_command(self._latest_u)
            self._free_timer.cancel()
            self.finished = True
            return
        if self._step_plant(self._latest_u, self.k):
            self.k += 1

    def _step_plant(self, u, k: int) -> bool:
        """Integrate period k; a plant that cannot go on (``PlantFailure``) fails the node, naming why."""
        try:
            self._stepped(self.plant.step(np.asarray(u, dtype=float), self.dt))
            return True
        except PlantFailure as exc:
            if self._free_timer is not None:
                self._free_timer.cancel()
            self.fail(exc.during_step(k * self.dt_ns * 1e-9))
            return False

    def _publish_step(self) -> None:
        """Step k: /clock(t_k), then the plant's topics."""
        self._publish_clock()
        self._publish_state()

    def _publish_clock(self) -> None:
        t_ns = self.k * self.dt_ns
        self.pub_clock.publish(encode_clock(t_ns))
        self.set_sim_time(t_ns)

    def _publish_state(self) -> None:
        """Step k's plant topics: what the sensors measure (the controller's input first), the truth, the vectors."""
        if self.failure:
            return
        t_ns = self.k * self.dt_ns
        eta = np.asarray(self.plant.eta, dtype=float)
        applied = np.asarray(self.plant.applied, dtype=float)
        x_seen, eta_seen, applied_seen = self.sensors.measure(self.x, eta, applied)
        seen = np.concatenate([x_seen, eta_seen]).tolist()
        self.pub_state.publish(self._state_codec.encode(t_ns, seen + np.asarray(applied_seen).tolist()))
        self.pub_truth.publish(self._truth_codec.encode(t_ns, self.x.tolist() + eta.tolist() + applied.tolist()))
        values = [seen[0:3], seen[3:6]] if self.topics.vectors else []      # sigma, omega (three of each)
        if self.system.state_vector_values is not None:
            values += list(self.system.state_vector_values(self.objects, x_seen, eta_seen))
        for (pub, codec), v in zip(self._vectors, values):
            pub.publish(codec.encode(t_ns, *v))
        self.progress(f"controller_node on {self.command_topic}")

    def _on_command(self, data: bytes) -> None:
        if not self.started or self.finished:
            return
        topic = self.command_topic
        try:
            t_ns, u = self._decode_command(data)
        except CdrError as exc:
            self.get_logger().error(f"{topic}: refused: {exc}")
            return
        expected = self.k * self.dt_ns
        if t_ns != expected:
            self.get_logger().error(f"{topic}: stamp {t_ns} ns refused (expected {expected} ns)")
            return
        if not all(map(math.isfinite, u)):
            self.get_logger().error(f"{topic}: non-finite command {list(u)} refused")
            return
        if self.k >= self.steps:
            self._last_command(u)
            self.finished = True
            return
        self.k += 1
        held = self._recorders_behind()
        if not held:
            # Sim time advances to t_k+1 first: /clock needs no state, so the reference node
            # computes its sample for t_k+1 while this node actuates and integrates
            self._publish_clock()
        if not self._step_plant(u, self.k - 1):      # actuator limits, then RK4 over the period
            return
        if held:
            self._held = True
            self.progress("the recorder on /smrac/recorder_progress")
            return
        self._publish_state()


def main(args=None) -> int:
    return run_node(PlantNode, "plant_node", args)


if __name__ == "__main__":
    sys.exit(main())
