"""A controller of your own for the QArm twin: PD with gravity compensation, on measured angles.

    u_k = mu_k (r_ddot + kd (r_dot - v_k) + kp (r - y_k)) + g_k(y) / (n tau_stall,k xi_k),  |u_k| <= S_k

v_k is the backward difference of y_k through a first-order filter; g(y) the gravity torque
of the documented model (QArmTwin.gravity_torque) turned into PWM units. Two parts, as the
package's own controllers are built:
- `PdGravity`: the maths, with the batch protocol's step(stamp_ns, y, ref) -> ControlStep,
  so run_batch, scripts/robustness and the tuner can run it without ROS;
- `PdGravityNode`: a thin rclpy node around it, speaking the sim's topics (joint_states and
  reference in, joint_effort_cmd out, stamped with the state it answers, as lockstep wants).

Run it:  python pd_gravity.py --ros-args -r __ns:=/qarm
"""

from __future__ import annotations

import math
import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ehgo_control.control.gains import DEFAULT_MU, DEFAULT_SATURATION
from ehgo_control.control.reference_buffer import ReferenceBuffer, window_from_msg
from ehgo_control.control.types import ControlStep, Reference
from qarm_ros.qos import answer_qos
from qarm_sim.specs import ARM_JOINTS, PAPER_XI
from qarm_sim.twin import QArmTwin

SATURATION = DEFAULT_SATURATION  # S of eq. 19, as the shipped controllers clip


class PdGravity:
    """The control law: one `step` per sample, on the measured angles only."""

    def __init__(self, omega: float = 20.0, filter_rad_s: float = 150.0) -> None:
        self.kp, self.kd = omega * omega, 2.0 * omega
        self.filter_rad_s = filter_rad_s
        self.mu = np.array(DEFAULT_MU)
        self.saturation = np.array(SATURATION)
        self.model = QArmTwin()  # the documented model, for g(y) only
        self.to_u = 1.0 / (self.model.motors.torque_per_duty * np.array(PAPER_XI))
        self.last: tuple[int, np.ndarray] | None = None
        self.v = np.zeros(len(ARM_JOINTS))

    def step(self, stamp_ns: int, y: np.ndarray, ref: Reference) -> ControlStep:
        y = np.asarray(y, dtype=float)
        first = self.last is None
        if self.last is not None and stamp_ns > self.last[0]:
            dt = (stamp_ns - self.last[0]) * 1e-9
            a = 1.0 - math.exp(-self.filter_rad_s * dt)
            self.v = self.v + a * ((y - self.last[1]) / dt - self.v)
        self.last = (stamp_ns, y.copy())
        e1, e2 = ref.position - y, ref.velocity - self.v
        u_raw = self.mu * (ref.acceleration + self.kd * e2 + self.kp * e1) + self.model.gravity_torque(y) * self.to_u
        u = np.clip(u_raw, -self.saturation, self.saturation)
        return ControlStep(stamp_ns, u, u_raw, e1, e2, y, self.v.copy(), np.zeros_like(y), first)


class PdGravityNode(Node):
    """PdGravity on the sim's topics; a state waits until a reference window covers its stamp."""

    def __init__(self, namespace: str = "qarm", **kwargs: object) -> None:
        super().__init__("pd_gravity", namespace=namespace, **kwargs)
        self.law = PdGravity()
        self.refs = ReferenceBuffer()
        self.waiting: list[tuple[int, JointState]] = []
        self.newest = -1
        self.last_cmd: JointState | None = None
        self.pub = self.create_publisher(JointState, "joint_effort_cmd", answer_qos())  # see answer_qos
        self.create_subscription(JointState, "joint_states", self.on_state, 1)  # the newest state only
        self.create_subscription(JointTrajectory, "reference", self.on_reference, 100)

    def on_reference(self, msg: JointTrajectory) -> None:
        self.refs.add(window_from_msg(msg, [list(msg.joint_names).index(j) for j in ARM_JOINTS]))
        self.answer()

    def on_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp == self.newest:  # the same state again (the sim republishes it when it waits, e.g. on
            if self.last_cmd is not None and not self.waiting:  # un-pause): the same answer again
                self.pub.publish(self.last_cmd)
            return
        self.newest = stamp
        self.waiting.append((stamp, msg))
        self.answer()

    def answer(self) -> None:
        while self.waiting and self.refs.covers(self.waiting[0][0]):
            stamp, msg = self.waiting.pop(0)
            y = np.array([msg.position[list(msg.name).index(j)] for j in ARM_JOINTS])
            ref = self.refs.lookup(stamp)
            assert ref is not None
            out = self.law.step(stamp, y, ref)
            cmd = JointState(name=list(ARM_JOINTS), effort=out.u.tolist())
            cmd.header.stamp = msg.header.stamp
            self.pub.publish(cmd)
            self.last_cmd = cmd


def main(argv: list[str] | None = None) -> int:
    import rclpy

    rclpy.init(args=argv if argv is not None else sys.argv)
    node = PdGravityNode()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
