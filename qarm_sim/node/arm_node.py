"""The arm's ROS 2 node over a backend: the wire interface's arm topics, services and parameters.

One node for both arms (the backend seam, qarm_sim.loop.ArmBackend): `qarm_sim` puts the twin
behind it (qarm_sim.node.sim_node), `qarm_hil` the real arm's HIL board (qarm_sim.node.hil_node).
The node wires parameters and topics to the ROS-free loop (qarm_sim.loop.ArmLoop); the parts
get the loop and the few callables they need: the clock (lockstep or wall pacing), the command
interface, the services, the state publisher, the arm's drawing and the recorder it starts.

Publishes (relative to the namespace, default /qarm): joint_states, /clock, ground_truth (a
twin's only), pwm_duty, diagnostics, robot_markers, robot_description and arm_info; subscribes
joint_effort_cmd, joint_position_cmd, gripper_cmd, led_cmd, disturbance_cmd; services reset,
pause, step, estop, rearm. Every topic's type, QoS and field meanings are in qarm_ros.interface.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any, ClassVar

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from qarm_ros.launch import DEFAULT_NAMESPACE
from qarm_ros.logs import ThrottledLog, leveled
from qarm_ros.params import declare_all
from qarm_ros.realtime import set_realtime_priority
from qarm_sim.loop import ArmBackend, ArmLoop
from qarm_sim.node.clock import SimClock
from qarm_sim.node.commands import CommandInterface
from qarm_sim.node.publishing import Outbox, StatePublisher
from qarm_sim.node.recorder_supervisor import RecorderSupervisor
from qarm_sim.node.services import SimServices
from qarm_sim.node.visuals import RobotVisuals
from qarm_sim.settings import SimSettings


class ArmNode(Node):
    """The arm's node; a subclass says which parameters it has and makes its backend (`make_backend`)."""

    PARAMS: ClassVar[dict[str, tuple[Any, str]]] = {}
    RESTART_ONLY: ClassVar[set[str]] = set()

    def __init__(self, name: str, overrides: list[Parameter] | None = None,
                 namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__(name, namespace=namespace, parameter_overrides=overrides or [])
        values = declare_all(self, self.PARAMS, read_only=self.RESTART_ONLY)
        logger = self.get_logger()
        say = leveled(logger)
        self.settings, self.backend = self.make_backend(values, say)
        self.problems = ThrottledLog(logger)
        self.loop = ArmLoop(self.backend, self.settings, self.problems, say)
        self.add_on_set_parameters_callback(self._on_set)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.outbox = Outbox(self)
        s = self.settings
        self.recorder = RecorderSupervisor(self, s.scenario, s.record_dir, s.recorder_nice,
                                           on_progress=lambda: self.clock.on_recorder_progress(),
                                           when=lambda: self.loop.time, loop_qos=s.loop_qos)
        self.visuals = RobotVisuals(self, self.outbox.publisher, s.markers_rate_hz, s.markers_trail_s,
                                    s.control_rate_hz)
        self.publisher = StatePublisher(self.outbox, self.loop, self.counters, lambda: self.problems.counts,
                                        self.visuals.after_state, lambda: self.recorder.state)
        self.clock = SimClock(self.loop, self.publisher.publish_state, self._final,
                              lambda: self.commands.take_waiting(), lambda: self.recorder.backlog(self.outbox.counts),
                              self.recorder.alive, lambda period, cb: self.create_timer(period, cb, clock=steady),
                              say)
        self.commands = CommandInterface(self, self.loop, self.clock.advance)
        self.arm_services = SimServices(self, self.loop, self.publisher.publish_state, self.clock.resumed)
        self._recorder_due = s.record  # started by the first timer tick, once the node is accepted
        self.create_timer(0.05, self._wait_ready, clock=steady)
        self.create_timer(0.5, self._say_recorder_died, clock=steady)
        set_realtime_priority(s.realtime_priority)

    def make_backend(self, values: dict[str, Any], say: Any) -> tuple[SimSettings, ArmBackend]:
        raise NotImplementedError

    def change_problem(self, merged: dict[str, Any]) -> str | None:
        """Why a set of parameter values is refused, or None."""
        raise NotImplementedError

    def apply_live(self, new: dict[str, Any], merged: dict[str, Any]) -> None:
        """Hand changed live values to the backend."""

    def waits_for_loop(self) -> bool:
        """The first state waits for the loop to be matched too (run_experiment's start)."""
        return self.settings.lockstep and self.settings.start_paused

    def counters(self) -> dict[str, int]:
        """The loop's and the clock's counters, as diagnostics report them."""
        return {**asdict(self.loop.counters), **asdict(self.clock.counters)}

    def _final(self) -> None:
        self.loop.finish()
        self.publisher.publish_diagnostics()

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        merged = {**{n: self.get_parameter(n).value for n in self.PARAMS}, **new}
        reason = self.change_problem(merged)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.settings.update(new)
        self.apply_live(new, merged)
        return SetParametersResult(successful=True)

    def _wait_ready(self) -> None:
        """Start the recorder; once it matched every topic of the namespace that has a publisher, the state
        at t = 0 goes out.

        Even while paused: the trajectory and the controller start on it, so the first command is
        already there when the clock starts. A node that `waits_for_loop` (run_experiment's start)
        waits for its loop too, every reader of joint_states and a controller's command matched to
        it, so that nothing of the start is lost to a match not yet made: such a run holds each
        state once, and its answer.
        """
        if self.loop.ready:
            return
        if self._recorder_due:
            self._recorder_due = False
            self.recorder.start()
            return
        if self.recorder.ready() and (not self.waits_for_loop() or self._loop_matched()):
            self.loop.ready = True
            self.publisher.publish_state()
            self.clock.started()

    def _say_recorder_died(self) -> None:
        """While the arm does not step (before its first state, or paused), its diagnostics say at once that
        the recorder died, and when (run_experiment stops on it); stepping, they say it anyway."""
        self.recorder.alive()
        if self.recorder.state.startswith("died") and (not self.loop.ready or self.loop.paused):
            self.publisher.publish_diagnostics()

    def _loop_matched(self) -> bool:
        js = self.outbox.pubs["joint_states"]
        return js.pub.get_subscription_count() >= self.count_subscribers(js.topic_name) and self.commands.matched()

    def close(self) -> None:
        """Every way out: the backend first (a real arm writes zero PWM), then the recorder."""
        try:
            self.backend.close()
        finally:
            self.recorder.close()
