"""The three nodes for any system of the class but the aircraft (``smrac_ros.systems``).

``plant_node``, ``reference_node`` and ``controller_node`` start these when the scenario's
``system.name`` is not ``aircraft`` or ``system.module`` names a plug-in (``for_system``): the same
executables, the same lockstep protocol (``smrac_ros.ros.lockstep``), the topics of
``smrac_ros.ros.system_topics`` (``/<system>/state``, ``/<system>/attitude``, ``/<system>/body_rates``,
``/controller/<input>``, ...). Each node builds the system's run objects from the scenario
(``System.build``, deterministic) and uses its part: the plant, the reference, the law.

One step k is the in-process loop's step (``smrac_ros.systems.run_system``), so a recording equals
that run number for number: the controller reads x_k, eta_k, the actuators' positions (``applied_*``
in the state stamped t_k) and r(t_k), commands u_k, publishes it with the estimates it used, and
steps its estimates with u_k and those positions.

Lockstep only: the timer modes and the paced plant are the aircraft's (the scenario refuses them
for other systems).
"""

from __future__ import annotations

import math
from typing import List, Optional

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray

from smrac_ros.nodes.plant_node import PlantNode
from smrac_ros.nodes.reference_node import ReferenceNode
from smrac_ros.ros import diagnostics
from smrac_ros.ros.cdr import CdrError, decode_vector3_stamped
from smrac_ros.ros.lockstep import LOCKSTEP_QOS, LockstepNode
from smrac_ros.ros.system_topics import SystemTopics
from smrac_ros.systems import ClassSample, system_of


def _vector_publishers(node, topics: SystemTopics, codecs, names_and_offsets):
    """[(publisher, codec, offset)] of the Vector3Stamped topics that exist for this system."""
    if not topics.vectors:
        return []
    return [(node.create_publisher(Vector3Stamped, name, LOCKSTEP_QOS), codecs[name], offset)
            for name, offset in names_and_offsets]


class _SystemParts:
    """What the three nodes share: the system, its run objects and its topics."""

    def _setup_parts(self) -> None:
        self.system = system_of(self.scenario)
        self.objects = self.system.build(self.scenario)
        self.topics = SystemTopics(self.system, self.objects.controller.estimates.A_hat.shape[1])
        self.codecs = self.topics.codecs()
        self.single_publisher_topics = self.topics.single_publisher_topics()


class SystemPlantNode(_SystemParts, PlantNode):
    """The system's plant (``RunObjects.plant``): clock master, step k -> k+1 on the command stamped t_k."""

    def _setup_system(self) -> None:
        self._setup_parts()
        t = self.topics
        self.plant = self.objects.plant
        self.x = np.array(self.objects.x0, dtype=float)
        self.applied = [0.0] * len(self.system.input_labels)
        self.command_topic = t.command
        self.command_type = Vector3Stamped if t.vectors else Float64MultiArray
        self.pub_state = self.create_publisher(Float64MultiArray, t.state, LOCKSTEP_QOS)
        self._state_codec = self.codecs[t.state]
        n = self.system.n
        self._vectors = _vector_publishers(self, t, self.codecs, ((f"{t.prefix}/attitude", 0),
                                                                   (f"{t.prefix}/body_rates", n)))

    def _initial_command(self) -> list:
        return self.applied

    def _decode_command(self, data: bytes):
        if self.topics.vectors:
            t_ns, _frame, u = decode_vector3_stamped(data)
            return t_ns, np.array(u)
        return self.codecs[self.command_topic].decode(data)

    def _stepped(self, x) -> None:
        self.x = np.asarray(x, dtype=float)
        self.applied = np.asarray(self.plant.applied, dtype=float).tolist()
        if not np.all(np.isfinite(self.x)):
            t_end = (self.k + 1) * self.dt_ns * 1e-9
            self.fail(f"{self.system.name}: the state is not finite at t = {t_end:.6g} s: {self.x.tolist()}")

    def _last_command(self, u) -> None:
        """The in-process loop takes no step after the last command either."""

    def _publish_state(self) -> None:
        if self.failure:
            return
        t_ns = self.k * self.dt_ns
        x = self.x.tolist()
        eta = np.asarray(self.plant.eta, dtype=float).tolist()
        self.pub_state.publish(self._state_codec.encode(t_ns, x + eta + list(self.applied)))
        for pub, codec, lo in self._vectors:
            pub.publish(codec.encode(t_ns, *x[lo:lo + 3]))
        self.progress(f"controller_node on {self.command_topic}")

    def diagnostic_report(self) -> diagnostics.Report:
        finite = bool(np.all(np.isfinite(self.x)))
        return ((diagnostics.OK, "OK") if finite else (diagnostics.ERROR, "non-finite state")) + (
            {"system": self.system.name, "sim_time_s": self.k * self.dt_ns * 1e-9, "steps": self.k},)


class SystemReferenceNode(_SystemParts, ReferenceNode):
    """The system's reference (``RunObjects.reference``) for every /clock tick."""

    def _setup_system(self) -> None:
        self._setup_parts()
        t, n = self.topics, self.system.n
        self.maneuver = self.objects.reference
        self.pub_state = self.create_publisher(Float64MultiArray, "/reference/state", LOCKSTEP_QOS)
        self._state_codec = self.codecs["/reference/state"]
        self._vectors = _vector_publishers(self, t, self.codecs, (("/reference/attitude", 0),
                                                                   ("/reference/body_rates", n),
                                                                   ("/reference/body_accel", 2 * n)))

    def _publish(self, t_ns: int, v) -> None:
        self.pub_state.publish(self._state_codec.encode(t_ns, v))      # the controller's input first
        for pub, codec, lo in self._vectors:
            pub.publish(codec.encode(t_ns, *v[lo:lo + 3]))


class SystemControllerNode(_SystemParts, LockstepNode):
    """The system's law (``RunObjects.controller``: SMRAC, or a baseline) on the exact-stamp join of
    ``/<system>/state`` and ``/reference/state``."""

    def __init__(self, **kw) -> None:
        LockstepNode.__init__(self, "controller_node", **kw)
        self._setup_parts()
        t = self.topics
        self.controller = self.objects.controller
        self.dt = self.dt_ns * 1e-9
        n = self.system.n
        self._n_x, self._n_eta = 2 * n, len(self.system.eta_labels)
        q = LOCKSTEP_QOS
        ready = self.announce_ready("controller")      # before the command's publisher (see the aircraft's node)
        self.pub_command = self.create_publisher(Vector3Stamped if t.vectors else Float64MultiArray, t.command, q)
        self.pub_estimates = self.create_publisher(Float64MultiArray, "/controller/estimates", q)
        self.pub_diag = self.create_publisher(Float64MultiArray, "/controller/diagnostics", q)
        self._inputs = {t.state: None, "/reference/state": None}      # step k's, as they arrive
        ready.watch([self.create_subscription(Float64MultiArray, topic, self._taker(topic), q, raw=True)
                     for topic in self._inputs])
        self.k = 0
        self.last_error = math.nan
        self.progress(f"plant_node on {t.state}", startup=True)

    def _taker(self, topic: str):
        codec = self.codecs[topic]

        def take(data: bytes) -> None:
            try:
                t_ns, values = codec.decode(data)
            except CdrError as exc:
                self.get_logger().error(f"{topic}: refused: {exc}")
                return
            if t_ns != self.k * self.dt_ns:
                self.get_logger().error(f"{topic}: refused stamp {t_ns} ns (expected {self.k * self.dt_ns} ns)")
                return
            self._inputs[topic] = values
            self._act_when_joined()
        return take

    def _act_when_joined(self) -> None:
        state, r = self._inputs[self.topics.state], self._inputs["/reference/state"]
        if state is None or r is None or self.finished:
            self.progress("reference_node on /reference/state" if r is None else f"plant_node on {self.topics.state}")
            return
        t_ns = self.k * self.dt_ns
        self.set_sim_time(t_ns)
        x, eta = state[:self._n_x], state[self._n_x:self._n_x + self._n_eta]
        ref = ClassSample.from_vector(t_ns * 1e-9, r, self.system.n)
        u = np.asarray(self.controller.command(x, eta, ref), dtype=float)
        self._publish(t_ns, u, x, r)        # with the estimates u was computed with
        # the loop's step: the estimates advance with u_k and the actuators' positions measured at t_k
        self.controller.step_estimates(self.dt, u, state[self._n_x + self._n_eta:])
        self._inputs = dict.fromkeys(self._inputs)
        self.k += 1
        self.steps_done = self.k
        if self.k > self.steps:
            self.finished = True
        self.progress(f"plant_node on {self.topics.state}")

    def _publish(self, t_ns: int, u: np.ndarray, x, r) -> None:
        est = self.controller.estimates
        command = self.codecs[self.topics.command]
        self.pub_command.publish(command.encode(t_ns, *u.tolist()) if self.topics.vectors
                                 else command.encode(t_ns, u.tolist()))
        self.pub_estimates.publish(self.codecs["/controller/estimates"].encode(
            t_ns, est.A_hat.ravel().tolist() + est.B_hat.ravel().tolist()))
        self.last_error = float(self.system.error(x, r))
        saturated = float(np.count_nonzero(getattr(est, "saturated", ())))
        sigma_min = float(np.linalg.svd(est.B_hat, compute_uv=False).min())
        self.pub_diag.publish(self.codecs["/controller/diagnostics"].encode(t_ns, [self.last_error, saturated,
                                                                                   sigma_min]))

    def diagnostic_report(self) -> diagnostics.Report:
        return diagnostics.OK, "OK", {"system": self.system.name, "law": self.scenario["controller.law"],
                                      "error": self.last_error, "steps": self.k}


def flies_generic(name: str, parameter_overrides: Optional[List] = None) -> bool:
    """True when the node's parameters choose a system other than the aircraft.

    In-process nodes get their scenario as ``parameter_overrides``; a process reads it from its
    ``--ros-args`` (a params file, ``-p``): a short-lived node of the same name, with no parameter
    services and no /rosout, reads ``system.name`` and ``system.module`` from them first.
    """
    if parameter_overrides is not None:
        values = {p.name: p.value for p in parameter_overrides}
        return bool(values.get("system.module")) or values.get("system.name", "aircraft") != "aircraft"
    import rclpy
    probe = rclpy.create_node(name, start_parameter_services=False, enable_rosout=False)
    try:
        system = probe.declare_parameter("system.name", "aircraft").value
        module = probe.declare_parameter("system.module", "").value
    except Exception:          # a wrongly typed value: the real node names it
        return False
    finally:
        probe.destroy_node()
    return bool(module) or system != "aircraft"


def for_system(aircraft_cls, generic_cls, name: str):
    """The node factory of an executable: ``generic_cls`` for a system other than the aircraft."""
    def make(**kw):
        cls = generic_cls if flies_generic(name, kw.get("parameter_overrides")) else aircraft_cls
        return cls(**kw)
    make.__module__ = aircraft_cls.__module__       # ``--help`` prints the executable's own docstring
    return make


def node_classes(sc):
    """(reference, controller, plant) node classes for a scenario (``run_all --in-process``)."""
    from smrac_ros.systems import is_generic
    if is_generic(sc):
        return SystemReferenceNode, SystemControllerNode, SystemPlantNode
    from smrac_ros.nodes.controller_node import ControllerNode
    return ReferenceNode, ControllerNode, PlantNode
