"""ROS 2 node `qarm_sim`: the arm's hardware interface (the wire interface's arm topics) over a backend.

The node wires parameters and topics to a ROS-free loop (qarm_sim.loop.ArmLoop) and its
backend, the twin (qarm_sim.twin.QArmTwin); the parts get the loop and the few callables they
need: the clock (lockstep or wall pacing), the command interface, the services, the state
publisher, the arm's drawing and the recorder it starts.

Publishes (relative to the namespace, default /qarm): joint_states, /clock, ground_truth,
pwm_duty, diagnostics, robot_markers, robot_description and arm_info; subscribes
joint_effort_cmd, joint_position_cmd, gripper_cmd, led_cmd, disturbance_cmd; services reset,
pause, step. Every topic's type, QoS and field meanings are in qarm_ros.interface.
"""

from __future__ import annotations

import sys
from dataclasses import asdict

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from qarm_ros.errors import UserError
from qarm_ros.launch import DEFAULT_NAMESPACE, run_node
from qarm_ros.logs import ThrottledLog, leveled
from qarm_ros.params import declare_all
from qarm_ros.realtime import set_realtime_priority
from qarm_sim.disturbance import Disturbance
from qarm_sim.loop import ArmLoop
from qarm_sim.node.clock import SimClock
from qarm_sim.node.commands import CommandInterface
from qarm_sim.node.publishing import Outbox, StatePublisher
from qarm_sim.node.recorder_supervisor import RecorderSupervisor
from qarm_sim.node.services import SimServices
from qarm_sim.node.visuals import RobotVisuals
from qarm_sim.settings import PARAMS, RESTART_ONLY, SimSettings, change_problem
from qarm_sim.twin import QArmTwin, TwinConfig

SUMMARY = "MuJoCo twin of the Quanser QArm with the hardware's topics (PWM and position modes)."


class QArmSimNode(Node):
    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("qarm_sim", namespace=namespace, parameter_overrides=overrides or [])
        values = declare_all(self, PARAMS, read_only=RESTART_ONLY)
        try:
            self.twin = QArmTwin(TwinConfig.from_params(values))
            self.settings = SimSettings.from_params(values)
        except ValueError as exc:
            raise UserError(f"qarm_sim: {exc}") from None
        logger = self.get_logger()
        say = leveled(logger)
        self.problems = ThrottledLog(logger)
        self.loop = ArmLoop(self.twin, self.settings, self.problems, say)
        self.add_on_set_parameters_callback(self._on_set)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.outbox = Outbox(self)
        s = self.settings
        self.recorder = RecorderSupervisor(self, s.scenario, s.record_dir, s.recorder_nice,
                                           on_progress=lambda: self.clock.on_recorder_progress())
        self.visuals = RobotVisuals(self, self.outbox.publisher, s.markers_rate_hz, s.markers_trail_s,
                                    s.control_rate_hz)
        self.publisher = StatePublisher(self.outbox, self.loop, self.counters, lambda: self.problems.counts,
                                        self.visuals.after_state)
        self.clock = SimClock(self.loop, self.publisher.publish_state, self.publisher.publish_diagnostics,
                              lambda: self.commands.take_waiting(), lambda: self.recorder.backlog(self.outbox.counts),
                              self.recorder.alive, lambda period, cb: self.create_timer(period, cb, clock=steady),
                              say)
        self.commands = CommandInterface(self, self.loop, self.clock.advance)
        self.arm_services = SimServices(self, self.loop, self.publisher.publish_state, self.clock.resumed)
        self._recorder_due = s.record  # started by the first timer tick, once the node is accepted
        self.create_timer(0.05, self._wait_ready, clock=steady)
        set_realtime_priority(s.realtime_priority)
        logger.info(f"QArm twin up: {s.clock_mode} clock, {s.control_rate_hz:g} Hz, "
                    f"physics x{self.twin.config.substeps}, modes {self.twin.modes}")

    def counters(self) -> dict[str, int]:
        """The loop's and the clock's counters, as diagnostics report them."""
        return {**asdict(self.loop.counters), **asdict(self.clock.counters)}

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        merged = {**{n: self.get_parameter(n).value for n in PARAMS}, **new}
        reason = change_problem(merged)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.settings.update(new)
        if any(k.startswith("disturbance_") for k in new):
            self.twin.config.disturbance = Disturbance.from_params(merged)
        if "xi" in new:
            self.twin.xi = np.asarray(new["xi"], dtype=float)
        return SetParametersResult(successful=True)

    def _wait_ready(self) -> None:
        """Start the recorder; once it matched every topic of the namespace that has a publisher, the state
        at t = 0 goes out.

        Even while paused: the trajectory and the controller start on it, so the first command is
        already there when the clock starts. A lockstep sim that starts paused (run_experiment's)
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
        waits_for_loop = self.settings.lockstep and self.settings.start_paused
        if self.recorder.ready() and (not waits_for_loop or self._loop_matched()):
            self.loop.ready = True
            self.publisher.publish_state()
            self.clock.started()

    def _loop_matched(self) -> bool:
        js = self.outbox.pubs["joint_states"]
        return js.pub.get_subscription_count() >= self.count_subscribers(js.topic_name) and self.commands.matched()

    def close(self) -> None:
        self.recorder.close()


def main(argv: list[str] | None = None) -> int:
    return run_node("qarm_sim", SUMMARY, PARAMS, QArmSimNode, argv)


if __name__ == "__main__":
    sys.exit(main())
