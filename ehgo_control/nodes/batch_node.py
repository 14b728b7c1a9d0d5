"""`python -m ehgo_control.nodes.batch_node MODULE:NAME [--ros-args ...]`: any controller of the batch
protocol (control.types.Controller; NAME() makes one, as for scripts/robustness --controller-class) as
a node on the arm's topics, so that run_experiment --controller-exe runs it as it runs a node of yours.

It reads joint_states and the trajectory's reference windows; a state waits until a window covers
its stamp, then its answer is published on joint_effort_cmd (u per joint, with the state's stamp, the
answer QoS); a state sent again (lockstep, while the arm waits) gets the same answer again.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ehgo_control.control.controllers import load_factory
from ehgo_control.control.reference_buffer import ReferenceBuffer, window_from_msg
from qarm_ros.errors import UserError
from qarm_ros.interface import ARM_JOINTS, LOOP_QOS_PARAM, loop_qos_problem
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_ros.params import set_sim_time_default
from qarm_ros.stamps import stamp_to_ns
from qarm_ros.topics import publisher, subscription

SUMMARY = "A controller of the batch protocol (MODULE:NAME or file.py:NAME) on the arm's topics."


class BatchControllerNode(Node):
    def __init__(self, factory: str, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("batch_controller", namespace=namespace)
        loop_qos = self.declare_parameter("loop_qos", LOOP_QOS_PARAM[0],
                                          ParameterDescriptor(description=LOOP_QOS_PARAM[1], read_only=True)).value
        problem = loop_qos_problem(loop_qos)
        if problem:
            raise UserError(f"batch_controller: {problem}")
        set_sim_time_default(self)
        try:
            self.law = load_factory(factory)()
        except ValueError as exc:
            raise UserError(str(exc)) from None
        self.refs = ReferenceBuffer()
        self.waiting: list[tuple[int, np.ndarray, Any]] = []
        self.newest = -1
        self.last: JointState | None = None
        self.pub = publisher(self, "joint_effort_cmd")
        subscription(self, "joint_states", self.on_state, latest=True)
        subscription(self, "reference", self.on_reference)

    def on_reference(self, msg: Any) -> None:
        self.refs.add(window_from_msg(msg, [list(msg.joint_names).index(j) for j in ARM_JOINTS]))
        self.answer()

    def on_state(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        if stamp == self.newest:
            if self.last is not None and not self.waiting:
                self.pub.publish(self.last)
            return
        self.newest = stamp
        index = {n: i for i, n in enumerate(msg.name)}
        self.waiting.append((stamp, np.array([msg.position[index[j]] for j in ARM_JOINTS]), msg.header.stamp))
        self.answer()

    def answer(self) -> None:
        while self.waiting and self.refs.covers(self.waiting[0][0]):
            stamp, y, header_stamp = self.waiting.pop(0)
            ref = self.refs.lookup(stamp)
            assert ref is not None
            out = self.law.step(stamp, y, ref)
            cmd = JointState(name=list(ARM_JOINTS), effort=[float(v) for v in out.u])
            cmd.header.stamp = header_stamp
            self.pub.publish(cmd)
            self.last = cmd


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    user = argv[1: argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if not user or user[0].startswith("-"):
        if "-h" in user or "--help" in user:
            print(f"usage: python -m ehgo_control.nodes.batch_node MODULE:NAME [--ros-args ...]\n\n{SUMMARY}")
            return 0
        print("batch_node: error: give the controller's factory, MODULE:NAME or file.py:NAME", file=sys.stderr)
        return 2
    return run_node("batch_node", SUMMARY, {}, lambda: BatchControllerNode(user[0]),
                    [argv[0], *argv[argv.index("--ros-args"):]] if "--ros-args" in argv else [argv[0]])


if __name__ == "__main__":
    exit_process(main())
