"""controller_node: the scenario's law on its system's state (/<system>/state) and /reference/state.

The law is the system's (``System.build``: SMRAC on the class, the class's INDI, L1 and
incremental SMRAC built on it, or a law of the system's own, e.g. its simulator's); its topics are the system's
(``smrac_ros.ros.system_topics``). The command goes out on /controller/<input>, with the estimates
it was computed with and, after they step, the law's own diagnostics.

Two modes (``controller.mode``):

lockstep (default)
    Acts on step k when the state and the reference stamped exactly t_k = k dt have both
    arrived (our plant's lockstep): deterministic, equal to the sampled simulator.
timer
    Acts on a timer at ``scenario.control_rate_hz`` on its ROS clock (sim time from /clock with
    ``use_sim_time``, else wall time) with the latest state and reference, taken from any
    publisher (best-effort, volatile subscriptions). The estimates advance by the clock time
    elapsed since the previous tick. Inputs older than ``controller.max_input_age_s`` (or none
    yet) are stale: the estimates freeze, the inputs hold the last command computed from fresh
    inputs (zero before the first), /diagnostics goes to ERROR; it resumes by itself on fresh
    inputs. Stamps are data[0] = t_ns on the node's clock, as our topics carry them.

It is a managed (lifecycle) node. With ``controller.managed`` false (default) it configures and
activates itself at start, as an ordinary node; with true it starts unconfigured and waits for
``ros2 lifecycle set``: configure (validate the parameters, build the model, create the topics and
services), activate (start acting), deactivate (stop publishing, keep the estimates and take
inputs), cleanup (drop the model and the topics), shutdown.

"""

from __future__ import annotations

import sys

from pathlib import Path

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from smrac_ros.ros import diagnostics
from smrac_ros.ros.cdr import CdrError as LayoutError
from smrac_ros.ros.lockstep import LATEST_QOS, LOCKSTEP_QOS, LockstepNode, run_node
from smrac_ros.ros.params import plain, scenario_from_parameters
from smrac_ros.ros.system_topics import SystemTopics
from smrac_ros.scenario import ScenarioError, check_value
from smrac_ros.systems import system_of
from smrac_ros.systems.estimates import save_estimates

# what ``ros2 param set`` may change while running: scenario key -> SmracController.retune argument
RETUNE = {"controller.adapt": ("adapt", bool), "controller.nu": ("nu", float),
          "controller.dead_zone": ("dead_zone", np.array), "controller.Gamma1_diag": ("Gamma1", np.diag),
          "controller.Gamma2_diag": ("Gamma2", np.diag)}


class ControllerNode(LifecycleNodeMixin, LockstepNode):
    """The law on the exact-stamp join (lockstep) or on a timer with the latest inputs (timer)."""

    MODE_KEY = "controller.mode"
    MUTABLE_KEYS = tuple(RETUNE)

    def __init__(self, **kw) -> None:
        LockstepNode.__init__(self, "controller_node", **kw)
        LifecycleNodeMixin.__init__(self)
        self.dt = self.dt_ns * 1e-9
        self.controller = None
        self.active = False
        self._entities = []                 # what configure created and cleanup destroys
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.scenario["controller.managed"]:
            self.paused = True              # no watchdog while a manager decides
            self.get_logger().info("managed: unconfigured, waiting for 'ros2 lifecycle set /controller_node configure'")
        else:
            self.trigger_configure()
            self.trigger_activate()

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Validate the parameters, build the model, create the topics, services and timer."""
        try:
            self.scenario = scenario_from_parameters(self)
            self.system = system = system_of(self.scenario)
            objects = system.build(self.scenario)
        except ScenarioError as exc:
            self.get_logger().error(f"configure: invalid parameter: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.controller = objects.controller
        # the estimates' layout follows the regressor (a system's own extra terms add columns to A_hat), the
        # diagnostics' the law (INDI and L1 report their own signals after the common ones)
        self.topics = t = SystemTopics.of_run(system, objects)
        self.single_publisher_topics = t.single_publisher_topics()
        self._codecs = codecs = t.codecs()
        self._command, self._estimates, self._diagnostics = (codecs[t.command], codecs["/controller/estimates"],
                                                             codecs["/controller/diagnostics"])
        self._n_x, self._n_eta = 2 * system.n, len(system.eta_labels)
        self._diagnose = getattr(self.controller, "diagnostics", None)
        q = LOCKSTEP_QOS
        # the start handshake (said only while active: a managed node acts from activation on); its
        # publisher first, so that a peer which sees the command's publisher sees it too
        ready = None if self.timer_mode else self.announce_ready("controller", when=lambda: self.active)
        self.pub_command = self.create_publisher(Vector3Stamped if t.vectors else Float64MultiArray, t.command, q)
        self.pub_estimates = self.create_publisher(Float64MultiArray, "/controller/estimates", q)
        self.pub_diag = self.create_publisher(Float64MultiArray, "/controller/diagnostics", q)
        self._entities = [self.pub_command, self.pub_estimates, self.pub_diag,
                          self.create_service(Trigger, "~/reset_estimates", self._on_reset_estimates),
                          self.create_service(Trigger, "~/save_estimates", self._on_save_estimates)]
        self.k = 0
        self.state = None
        self.reference = None
        self._sigma_min_initial = diagnostics.min_singular_value(self.controller.estimates)
        self._inputs = f"{t.state} and /reference/state"
        # serialized bytes both ways (smrac_ros.ros.cdr): the message objects cost more than DDS
        if self.timer_mode:
            self.max_input_age_ns = int(self.scenario["controller.max_input_age_s"] * 1e9)
            self.latest = {t.state: None, "/reference/state": None}     # (t_ns, values)
            for topic in self.latest:
                self._entities.append(self.create_subscription(Float64MultiArray, topic, self._latest_taker(topic),
                                                               LATEST_QOS, raw=True))
            self._held_u = [0.0] * len(system.input_labels)
            self._last_tick_ns = None
            self.input_age_s = None
            self.stale = True
            self._entities.append(self.create_timer(self.dt_ns * 1e-9, self._tick))      # the node's ROS clock
        else:
            inputs = [self.create_subscription(Float64MultiArray, t.state, self._on_state, q, raw=True),
                      self.create_subscription(Float64MultiArray, "/reference/state", self._on_reference, q, raw=True)]
            ready.watch(inputs)
            self._entities += inputs + ready.entities
        self.progress(f"plant_node on {t.state}", startup=True)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.active, self.paused = True, False
        self.progress(f"plant_node on {self.topics.state}", startup=self.k == 0)
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Stop publishing; the estimates (and the latest inputs) are kept."""
        self.active, self.paused = False, True
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Drop the model, the topics, the services and the timer (back to unconfigured)."""
        from rclpy.publisher import Publisher
        from rclpy.service import Service
        from rclpy.subscription import Subscription
        destroy = {Publisher: self.destroy_publisher, Subscription: self.destroy_subscription,
                   Service: self.destroy_service}
        for entity in self._entities:
            destroy.get(type(entity), self.destroy_timer)(entity)
        self._entities = []
        self.controller = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self.active, self.paused = False, True
        return self.on_cleanup(state) if self.controller is not None else TransitionCallbackReturn.SUCCESS

    def diagnostic_report(self) -> diagnostics.Report:
        if self.controller is None or not self.active:
            return (diagnostics.WARN, "inactive (lifecycle)" if self.controller is not None else "unconfigured (lifecycle)",
                    {"steps": self.steps_done})
        return diagnostics.controller_report(self.system, self.controller, self.timer_mode,
                                             self.input_age_s if self.timer_mode else None,
                                             self.scenario["controller.max_input_age_s"], self.k,
                                             self._sigma_min_initial, self._inputs)

    # -- changes while running --------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Adaptation on/off, nu, the dead zone and the Gammas change live; a bad value is refused."""
        changes, values = {}, {}
        if self.controller is None:          # unconfigured: checked at configure
            return SetParametersResult(successful=True)
        for p in params:
            if p.name not in RETUNE:
                continue                         # read-only keys are refused by rclpy itself
            value = plain(p.value)
            try:
                values[p.name] = check_value(p.name, value, self.system.n)     # a per-axis key: one per degree of freedom
            except ScenarioError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            arg, convert = RETUNE[p.name]
            changes[arg] = convert(values[p.name])
        if changes:
            retune = getattr(self.controller.estimates, "retune", None)
            if retune is None:
                return SetParametersResult(successful=False, reason=f"controller.law {self.scenario['controller.law']}: "
                                                                    "its estimates do not change while running")
            try:
                retune(**changes)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=f"controller: {exc}")
            self.scenario.values.update(values)
            self.get_logger().info(f"changed while running: {values}")
        return SetParametersResult(successful=True)

    def _on_reset_estimates(self, _request, response):
        if self.controller is None:
            response.success, response.message = False, "unconfigured"
            return response
        reset = getattr(self.controller, "reset_estimates", None)
        if reset is None:
            response.success, response.message = False, f"controller.law {self.scenario['controller.law']} learns no estimates"
            return response
        reset()
        response.success, response.message = True, "A_hat, B_hat reset to the nominal model"
        self.get_logger().info(response.message)
        return response

    def _on_save_estimates(self, _request, response):
        smrac = self.controller.estimates
        path = Path(self.scenario["controller.save_estimates_file"])
        try:
            written = save_estimates(path, smrac.A_hat, smrac.B_hat, scenario=self.scenario["scenario.name"],
                                     t_s=self.get_clock().now().nanoseconds * 1e-9)
        except OSError as exc:
            response.success, response.message = False, f"{path}: cannot write ({exc.strerror})"
        else:
            response.success, response.message = True, f"A_hat, B_hat saved to {written.resolve()}"
        self.get_logger().info(response.message)
        return response

    # -- timer mode -------------------------------------------------------------------------
    def _latest_taker(self, topic: str):
        codec = self._codecs[topic]

        def take(data: bytes) -> None:
            try:
                self.latest[topic] = codec.decode(data)
            except LayoutError as exc:
                self.get_logger().error(f"{topic}: refused: {exc}", throttle_duration_sec=1.0)
        return take

    def _tick(self) -> None:
        """One control period on the timer: act on fresh inputs, hold on stale ones."""
        if not self.active:
            self._last_tick_ns = None
            return
        now = self.get_clock().now().nanoseconds
        dt = self.dt if self._last_tick_ns is None else (now - self._last_tick_ns) * 1e-9
        self._last_tick_ns = now
        self.progress(f"inputs on {self._inputs}")
        state, ref = self.latest[self.topics.state], self.latest["/reference/state"]
        self.input_age_s = None if state is None or ref is None else max(now - state[0], now - ref[0]) * 1e-9
        stale = self.input_age_s is None or abs(self.input_age_s) * 1e9 > self.max_input_age_ns
        if stale:
            if not self.stale:
                self.get_logger().error(f"inputs stale ({self.input_age_s} s > controller.max_input_age_s): "
                                        f"estimates frozen, {self.system.input_name} held")
            self.stale = True
            self._publish_command(now, self._held_u)
            return
        if self.stale:
            self.get_logger().info("fresh inputs: acting")
        self.stale = False
        (_, v), (t_ref, r) = state, ref
        x, eta, applied = self._split(v)
        u = np.asarray(self.controller.command(x, eta, self.system.sample_of(t_ref * 1e-9, r)), dtype=float)
        self._held_u = u.tolist()
        self._publish_step(now, u, dt, applied, x, r)
        if self.scenario["plant.real_time_factor"] > 0 and now >= self.steps * self.dt_ns:
            self.finished = True             # our free-running stack (sim time): the run ends

    # -- lockstep ---------------------------------------------------------------------------

    def _split(self, v):
        """(x, eta, applied) of a state message's numbers."""
        n_x, n_eta = self._n_x, self._n_eta
        return np.asarray(v[:n_x]), np.asarray(v[n_x:n_x + n_eta]), np.asarray(v[n_x + n_eta:])

    def _accept(self, topic, data: bytes):
        try:
            t_ns, values = self._codecs[topic].decode(data)
        except LayoutError as exc:
            self.get_logger().error(f"{topic}: refused: {exc}")
            return None
        expected = self.k * self.dt_ns
        if t_ns != expected:
            kind = "stale or duplicate" if t_ns < expected else "from the future"
            self.get_logger().error(f"{topic}: refused {kind} stamp {t_ns} ns (expected {expected} ns)")
            return None
        return values

    def _on_state(self, data: bytes) -> None:
        v = self._accept(self.topics.state, data)
        if v is not None:
            self.state = v                         # x, eta and the actuators' measured positions at t_k
            self._maybe_act()

    def _on_reference(self, data: bytes) -> None:
        v = self._accept("/reference/state", data)
        if v is not None:
            self.reference = v
            self._maybe_act()

    def _maybe_act(self) -> None:
        if self.state is None or self.reference is None or self.finished or not self.active:
            self.progress("reference_node on /reference/state" if self.reference is None
                          else f"plant_node on {self.topics.state}")
            return
        t_ns = self.k * self.dt_ns
        self.set_sim_time(t_ns)
        x, eta, applied = self._split(self.state)
        r = self.reference
        u = np.asarray(self.controller.command(x, eta, self.system.sample_of(t_ns * 1e-9, r)), dtype=float)
        self._publish_step(t_ns, u, self.dt, applied, x, r)
        self.state = self.reference = None
        if self.k > self.steps:
            self.finished = True
        self.progress(f"plant_node on {self.topics.state}")


    def _publish_command(self, t_ns: int, u) -> None:
        u = [float(v) for v in u]
        self.pub_command.publish(self._command.encode(t_ns, *u) if self.topics.vectors else self._command.encode(t_ns, u))

    def _publish_step(self, t_ns: int, u, dt: float, applied, x, r) -> None:
        """Publish the command and the estimates it used, step the estimates (with the actuators' positions
        measured at t_k, as the in-process loop), publish the law's diagnostics."""
        est = self.controller.estimates
        self._publish_command(t_ns, u)
        self.pub_estimates.publish(self._estimates.encode(t_ns, est.A_hat.ravel().tolist() + est.B_hat.ravel().tolist()))
        self.controller.step_estimates(dt, u, applied)
        if self._diagnose is not None:
            diag = self._diagnose().tolist()
        else:                  # a law without its own signals: the system's error, saturation, sigma_min(B_hat)
            diag = [float(self.system.error(x, np.asarray(r))), float(np.count_nonzero(getattr(est, "saturated", ()))),
                    diagnostics.min_singular_value(est)]
        self.pub_diag.publish(self._diagnostics.encode(t_ns, diag))
        self.k += 1
        self.steps_done = self.k


def main(args=None) -> int:
    return run_node(ControllerNode, "controller_node", args)


if __name__ == "__main__":
    sys.exit(main())
