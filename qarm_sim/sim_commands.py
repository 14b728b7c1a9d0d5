"""The sim's command interface: its command topics, their validation, counters and the watchdog.

Subscribes (relative to the namespace): joint_effort_cmd (PWM mode, u_k by joint name, stamped
with the state it answers), joint_position_cmd (position mode, 4 angles), gripper_cmd, led_cmd
and disturbance_cmd. What a message means is decided by `qarm_sim.validation` (no rclpy); here
a rejected one is counted by kind and logged (rate-limited), and nothing it carried is applied.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from qarm_sim.ros_common import ThrottledLog, stamp_to_ns
from qarm_sim.validation import (
    DISTURBANCE_KEYS,
    GRIPPER_CLOSED_RAD,
    CommandRejected,
    Watchdog,
    disturbance_update,
    effort_command,
    gripper_goal,
    led_rgb,
    position_command,
)

if TYPE_CHECKING:
    from qarm_sim.sim_node import QArmSimNode


class CommandInterface:
    """Everything that reaches the twin from outside: PWM u, position goals, gripper, LED, disturbance."""

    def __init__(self, node: QArmSimNode, qos: Any) -> None:
        self.node = node
        self.twin = node.twin
        self.problems = ThrottledLog(node.get_logger())
        self.sub_effort = node.create_subscription(JointState, "joint_effort_cmd", self.on_effort, qos)
        node.create_subscription(Float64MultiArray, "joint_position_cmd", self.on_position, qos)
        node.create_subscription(Float64, "gripper_cmd", self.on_gripper, qos)
        node.create_subscription(Float64MultiArray, "led_cmd", self.on_led, qos)
        node.create_subscription(JointState, "disturbance_cmd", self.on_disturbance, qos)
        self.gripper = 0.0
        self.gripper_goal = 0.0
        self.led = [0.0, 0.0, 0.0]
        self.last_cmd_stamp: int | None = None
        self.watchdog = Watchdog()
        self.torque_off_reported = False
        self.got_first_command = False

    def _reject(self, exc: CommandRejected) -> None:
        self.problems(exc.kind, str(exc))

    def on_effort(self, msg: JointState) -> None:
        try:
            u = effort_command(msg.name, msg.effort, ~self.twin.position_mask)
        except CommandRejected as exc:
            self._reject(exc)
            return
        stamp = stamp_to_ns(msg.header.stamp)
        now = self.twin.time_ns
        lockstep = self.node.sim_clock.lockstep
        if stamp > now:
            self.problems("future_command", f"joint_effort_cmd stamped {stamp * 1e-9:.3f} s, after the latest "
                                            f"state ({now * 1e-9:.3f} s); ignored")
            return
        # Both clocks: a command answers a state the sim published. Lockstep steps on the answer
        # to the latest state, so only that one counts; on the wall clock a late answer (one
        # period or a few) is applied, as the hardware would, but not one older than the watchdog.
        too_old = stamp != now if lockstep else now - stamp > int(float(self.node.p["command_timeout_s"]) * 1e9)
        if too_old:
            self.problems("stale_command", f"joint_effort_cmd answers the state of {stamp * 1e-9:.3f} s, "
                                           f"not the latest ({now * 1e-9:.3f} s); ignored")
            return
        self._accept(stamp)
        self.twin.set_u(u)
        if lockstep and stamp == self.twin.time_ns:
            self.node.sim_clock.advance()

    def on_position(self, msg: Float64MultiArray) -> None:
        try:
            goal, clipped = position_command(msg.data)
        except CommandRejected as exc:
            self._reject(exc)
            return
        if clipped:
            self.problems("position_clipped", "joint_position_cmd: goal clipped to the joint limits")
        self._accept(self.twin.time_ns)
        self.twin.set_position_goal(goal)
        if self.node.sim_clock.lockstep and all(m == "position" for m in self.twin.config.modes):
            self.node.sim_clock.advance()

    def _accept(self, stamp: int) -> None:
        self.node.counters["commands"] += 1
        self.last_cmd_stamp = stamp
        self.watchdog.fed(self.twin.time_ns)
        self.got_first_command = True
        if self.torque_off_reported:
            self.node.get_logger().info("valid commands again: torque on")
            self.torque_off_reported = False

    def on_gripper(self, msg: Float64) -> None:
        try:
            self.gripper_goal = gripper_goal(msg.data)
        except CommandRejected as exc:
            self._reject(exc)

    def on_led(self, msg: Float64MultiArray) -> None:
        try:
            self.led = led_rgb(msg.data)
        except CommandRejected as exc:
            self._reject(exc)

    def on_disturbance(self, msg: JointState) -> None:
        """Per named joint: position = amplitude, velocity = frequency (Hz), effort = phase (rad); enables it."""
        current = {k: self.node.p[k] for k in (*DISTURBANCE_KEYS, "disturbance_enabled")}
        try:
            values = disturbance_update(current, msg.name, msg.position, msg.velocity, msg.effort)
        except CommandRejected as exc:
            self._reject(exc)
            return
        result = self.node.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
        if not result.successful:
            self.problems("bad_disturbance_cmd", f"disturbance_cmd refused: {result.reason}")

    def take_waiting(self) -> None:
        """Handle effort commands already received but not yet dispatched.

        rclpy's executor runs a ready timer before a ready subscription, so a command that
        arrived in time would otherwise be applied one period late.
        """
        sub = self.sub_effort
        with sub.handle:
            while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                self.on_effort(taken[0])

    def before_step(self) -> None:
        """The watchdog, checked before every physics step: it guards the PWM joints only.

        A joint in position mode holds its latest goal (from the start: the pose at start-up or
        reset) until the next one, as Quanser's driver rewrites its latest command every tick
        and a Dynamixel in position mode holds its goal. With PWM joints beside them, the
        watchdog zeroes only the PWM joints' u.
        """
        twin = self.twin
        if twin.position_mask.all() or not twin.torque_enabled or self.watchdog.tripped:
            return
        timeout_s = self.node.p["command_timeout_s"]
        if not self.watchdog.expired(twin.time_ns, int(float(timeout_s) * 1e9)):
            return
        self.watchdog.tripped = True
        if twin.any_position:
            twin.pwm_off()
            what = "PWM joints at zero duty; position-mode joints hold their goal"
        else:
            twin.torque_off()
            what = "torque off (zero duty)"
        self.node.counters["watchdog_trips"] += 1
        if not self.torque_off_reported:
            self.node.get_logger().warning(f"no valid command for {timeout_s} s of sim time: {what}")
            self.torque_off_reported = True

    def after_step(self) -> None:
        """The gripper moves towards its goal at its rated speed."""
        rate = GRIPPER_CLOSED_RAD * 2.0 / self.twin.config.control_rate_hz
        self.gripper += max(-rate, min(rate, self.gripper_goal - self.gripper))

    def reset(self) -> None:
        self.watchdog.fed(0)

