"""ROS 2 node `trajectory`: streams joint references r_k1, r_k1_dot, r_k1_ddot in sim time.

Subscribes joint_states (the first one fixes the start pose and time) and publishes on
`reference` a trajectory_msgs/JointTrajectory window every `publish_every` states (sooner when stamps skip):
header.stamp = that state's stamp, points[i] at time_from_start = i / control_rate_hz
(`horizon` points, so consecutive windows overlap), with positions, velocities and
accelerations from the analytic reference (see ehgo_control/reference.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ehgo_control.control.reference import (
    CartesianReference,
    CirclePath,
    JointReference,
    JointSinusoid,
    JointSteps,
    SmoothStart,
)
from ehgo_control.control.types import Reference
from qarm_ros import interface
from qarm_ros.errors import UserError
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_ros.logs import ThrottledLog
from qarm_ros.params import declare_all, set_sim_time_default
from qarm_ros.stamps import set_stamp, stamp_to_ns
from qarm_ros.topics import publisher, subscription
from qarm_sim.kinematics import WorkspaceError
from qarm_sim.specs import ARM_JOINTS, JOINT_LOWER, JOINT_UPPER, N_ARM
from qarm_sim.validation import finite_list

PARAMS: dict[str, tuple[Any, str]] = {
    "path": ("circle", "circle (the paper's tool-point circle), joint_sine or joint_steps"),
    "circle_center_x": (0.4, "m (paper: 0.4)"),
    "circle_center_y": (0.2, "m (paper: 0.2)"),
    "circle_radius": (0.1, "m (paper: 0.1)"),
    "circle_frequency": (0.125, "Hz (paper: 0.125)"),
    "circle_height": (0.20, "m, tool height (not in the paper; 0.20 keeps every joint well inside its range)"),
    "wrist_angle": (0.0, "rad, the tool orientation about the forearm (the wrist does not move the point)"),
    "sine_offset": ([0.0] * N_ARM, "joint_sine: rad"),
    "sine_amplitude": ([0.1, 0.1, 0.1, 0.0], "joint_sine: rad"),
    "sine_frequency": ([0.5] * N_ARM, "joint_sine: Hz"),
    "sine_phase": ([0.0] * N_ARM, "joint_sine: rad"),
    "step_times": ([0.0], "joint_steps: s from the start"),
    "step_targets": ([0.0] * N_ARM, "joint_steps: 4 angles per step time, flattened"),
    "start_v_max": (1.0, "rad/s, bound of the blend from the start pose onto the path"),
    "start_a_max": (1.5, "rad/s^2, bound of the blend"),
    "start_duration": (0.0, "s, blend duration; 0 picks the shortest within the bounds"),
    "control_rate_hz": (500.0, "spacing of the points in a window"),
    "horizon": (10, "points per window (covers late delivery)"),
    "publish_every": (5, "publish a window every this many joint states (< horizon, so windows overlap)"),
    "loop_qos": interface.LOOP_QOS_PARAM,
}
SUMMARY = "Reference generator: the paper's tool-point circle through QArm IK, or joint-space tests."


class TrajectoryNode(Node):
    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("trajectory", namespace=namespace, parameter_overrides=overrides or [])
        declare_all(self, PARAMS, read_only=PARAMS)
        set_sim_time_default(self)
        self.p = {n: self.get_parameter(n).value for n in PARAMS}
        self.problems = ThrottledLog(self.get_logger())
        try:
            self.target = self._build_target(self.p)
        except (WorkspaceError, ValueError) as exc:
            raise UserError(f"trajectory: {exc}") from None
        self.period_ns = round(1e9 / float(self.p["control_rate_hz"]))
        self.horizon = int(self.p["horizon"])
        self.every = int(self.p["publish_every"])
        if not 1 <= self.every <= self.horizon:
            raise UserError("trajectory: horizon must be >= 1 and 1 <= publish_every <= horizon")
        problem = interface.loop_qos_problem(self.p["loop_qos"])
        if problem:
            raise UserError(f"trajectory: {problem}")
        self.since = 0
        self.ref: JointReference | None = None
        self.t0 = 0
        self.window_end = -1  # the stamp of the last window's last point
        self.last_stamp = -1
        self.cache: dict[int, Reference] = {}
        self.pub = publisher(self, "reference")
        self.spec = interface.topic("reference")
        # One message reused for every window: publish() serializes at once.
        self._msg = JointTrajectory(joint_names=list(ARM_JOINTS))
        for i in range(self.horizon):
            off = i * self.period_ns
            self._msg.points.append(JointTrajectoryPoint(
                time_from_start=Duration(sec=off // 1_000_000_000, nanosec=off % 1_000_000_000)))
        subscription(self, "joint_states", self._on_joint_states, latest=True)

    @staticmethod
    def _build_target(p: dict[str, Any]) -> JointReference:
        kind = p["path"]
        if kind == "circle":
            path = CirclePath(p["circle_center_x"], p["circle_center_y"], p["circle_radius"],
                              p["circle_frequency"], p["circle_height"])
            return CartesianReference(path, seed=[0.0, 0.0, 0.0], wrist_angle=float(p["wrist_angle"]))
        if kind == "joint_sine":
            for name in ("sine_offset", "sine_amplitude", "sine_frequency", "sine_phase"):
                reason = finite_list(p[name], N_ARM, name)
                if reason:
                    raise ValueError(reason)
            lo = np.asarray(p["sine_offset"]) - np.abs(p["sine_amplitude"])
            hi = np.asarray(p["sine_offset"]) + np.abs(p["sine_amplitude"])
            for k in range(N_ARM):
                if lo[k] < JOINT_LOWER[k] or hi[k] > JOINT_UPPER[k]:
                    raise WorkspaceError(f"joint_sine reaches [{lo[k]:.3f}, {hi[k]:.3f}] rad on {ARM_JOINTS[k]}, "
                                         f"past its limit [{JOINT_LOWER[k]:.3f}, {JOINT_UPPER[k]:.3f}]")
            return JointSinusoid(p["sine_offset"], p["sine_amplitude"], p["sine_frequency"], p["sine_phase"])
        if kind == "joint_steps":
            flat = list(p["step_targets"])
            times = list(p["step_times"])
            if len(flat) != N_ARM * len(times):
                raise ValueError(f"step_targets needs {N_ARM} values per step time, got {len(flat)}")
            targets = [flat[i * N_ARM:(i + 1) * N_ARM] for i in range(len(times))]
            for tgt in targets:
                for k in range(N_ARM):
                    if not JOINT_LOWER[k] <= tgt[k] <= JOINT_UPPER[k]:
                        raise WorkspaceError(f"joint_steps target {tgt[k]:.3f} rad on {ARM_JOINTS[k]} is past "
                                             f"its limit [{JOINT_LOWER[k]:.3f}, {JOINT_UPPER[k]:.3f}]")
            return JointSteps(times, targets)
        raise ValueError(f"path must be circle, joint_sine or joint_steps, got {kind!r}")

    def _start(self, stamp: int, q0: np.ndarray) -> None:
        self.t0 = stamp
        self.cache.clear()
        if isinstance(self.target, CartesianReference):
            self.target.restart()
        start = SmoothStart(self.target, q0, float(self.p["start_v_max"]), float(self.p["start_a_max"]),
                            float(self.p["start_duration"]))
        self.ref = start
        self.get_logger().info(f"reference starts at t = {stamp * 1e-9:.3f} s, blend {start.duration:.2f} s")

    def _on_joint_states(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        if stamp == self.last_stamp:
            # The sim republishes a state nobody answered (lockstep): send the last window again,
            # for a reader that matched after it went out (volatile QoS keeps no history for it).
            if self.ref is not None:
                self.pub.publish(self._msg)
            return
        if self.ref is None or stamp < self.last_stamp:
            try:
                index = {n: i for i, n in enumerate(msg.name)}
                q0 = np.array([msg.position[index[j]] for j in ARM_JOINTS], dtype=float)
            except (KeyError, IndexError):
                self.problems("bad_joint_states", "joint_states lacks an arm joint; waiting")
                return
            if not np.isfinite(q0).all():
                self.problems("bad_joint_states", "joint_states position not finite; waiting")
                return
            self._start(stamp, q0)
            self.since = 0
        self.last_stamp = stamp
        # Every `every` states, and sooner when the states' stamps skip periods (a real arm's late host):
        # the last window must cover this state and the next `every - 1` periods.
        if self.since % self.every == 0 or stamp + (self.every - 1) * self.period_ns > self.window_end:
            self._publish(stamp)
            self.since = 0
        self.since += 1

    def _point(self, t_ns: int) -> Reference:
        ref = self.cache.get(t_ns)
        if ref is None:
            assert self.ref is not None
            ref = self.ref((t_ns - self.t0) * 1e-9)
            self.cache[t_ns] = ref
            if len(self.cache) > 4 * self.horizon:
                for key in sorted(self.cache)[: len(self.cache) - 2 * self.horizon]:
                    del self.cache[key]
        return ref

    def _publish(self, stamp: int) -> None:
        self.window_end = stamp + (self.horizon - 1) * self.period_ns
        msg = self._msg
        set_stamp(msg.header.stamp, stamp)
        for i, pt in enumerate(msg.points):
            ref = self._point(stamp + i * self.period_ns)
            interface.encode(self.spec, pt, {"r": ref.position.tolist(), "r_dot": ref.velocity.tolist(),
                                             "r_ddot": ref.acceleration.tolist()})
        self.pub.publish(msg)


def main(argv: list[str] | None = None) -> int:
    return run_node("trajectory", SUMMARY, PARAMS, TrajectoryNode, argv)


if __name__ == "__main__":
    exit_process(main())
