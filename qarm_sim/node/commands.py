"""The arm's command topics: joint_effort_cmd, joint_position_cmd, gripper_cmd, led_cmd and
disturbance_cmd, handed to the loop (qarm_sim.loop), which decides what a message means.

A command that answers the latest state in lockstep steps the clock (`on_answer`). The
disturbance is a set of the node's parameters, so a disturbance_cmd goes through them and
their checks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from qarm_ros import interface
from qarm_ros.stamps import stamp_to_ns
from qarm_ros.topics import subscription
from qarm_sim.loop import ArmLoop
from qarm_sim.validation import DISTURBANCE_KEYS, CommandRejected, disturbance_update


class CommandInterface:
    """Subscribes the command topics of `node`'s namespace and hands each message to `loop`."""

    def __init__(self, node: Any, loop: ArmLoop, on_answer: Callable[[], None]) -> None:
        self.node = node
        self.loop = loop
        self.on_answer = on_answer
        self.sub_effort = subscription(node, "joint_effort_cmd", self.on_effort, latest=True)
        self.sub_position = subscription(node, "joint_position_cmd", self.on_position, latest=True)
        subscription(node, "gripper_cmd", self.on_gripper)
        subscription(node, "led_cmd", self.on_led)
        subscription(node, "disturbance_cmd", self.on_disturbance)
        self.disturbance_spec = interface.topic("disturbance_cmd")

    def matched(self) -> bool:
        """A controller's commands can reach the arm: a publisher of the command its joints take is matched."""
        arm = self.loop.backend
        sub = self.sub_position if arm.position_mask.all() else self.sub_effort
        return sub.get_publisher_count() > 0

    def on_effort(self, msg: JointState) -> None:
        if self.loop.effort(stamp_to_ns(msg.header.stamp), msg.name, msg.effort):
            self.on_answer()

    def on_position(self, msg: Float64MultiArray) -> None:
        if self.loop.position(msg.data):
            self.on_answer()

    def on_gripper(self, msg: Float64) -> None:
        self.loop.set_gripper(msg.data)

    def on_led(self, msg: Float64MultiArray) -> None:
        self.loop.set_led(msg.data)

    def on_disturbance(self, msg: JointState) -> None:
        """Per named joint: amplitude, frequency (Hz) and phase (rad) of delta_k; it enables it."""
        current = {k: self.node.get_parameter(k).value for k in (*DISTURBANCE_KEYS, "disturbance_enabled")}
        fields = self.disturbance_spec.fields
        try:
            values = disturbance_update(current, msg.name, *(getattr(msg, fields[m])
                                                            for m in ("amplitude", "frequency", "phase")))
        except CommandRejected as exc:
            self.loop.problems(exc.kind, str(exc))
            return
        result = self.node.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
        if not result.successful:
            self.loop.problems("bad_disturbance_cmd", f"disturbance_cmd refused: {result.reason}")

    def take_waiting(self) -> None:
        """Handle effort commands already received but not yet dispatched.

        rclpy's executor runs a ready timer before a ready subscription, so a command that
        arrived in time would otherwise be applied one period late.
        """
        sub = self.sub_effort
        with sub.handle:
            while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                self.on_effort(taken[0])
