"""ROS 2 node `ehgo_controller`: the paper's output-feedback controller on measured angles only.

Reads joint_states (only `position`, by joint name), reference windows, arm_info (the arm's
clock mode) and, on the twin, ground_truth; publishes, per joint state and stamped with it,
joint_effort_cmd (u after eq. 19), observer_state (eqs. 16-18), controller_state (e1, e2,
Gamma of eq. 11, u) and sigma_true (eq. 3, display only); controller_status at
diagnostics_rate_hz. The meaning of every field is the wire interface's (qarm_ros.interface).
The maths is in ehgo_control.control; when a sample is computed, in its reference gate.
"""

from __future__ import annotations

import json
import time
from typing import Any, cast

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ehgo_control.control.controller import bridged_states
from ehgo_control.control.controllers import make_controller
from ehgo_control.control.gains import GainError, mu_of
from ehgo_control.control.reference_gate import ReferenceGate
from ehgo_control.control.types import ControlStep, SpeedController, Tunable
from ehgo_control.nodes.controller_io import (
    Answers,
    InputRejected,
    StatesWatch,
    loop_status,
    measured_angles,
    measured_speeds,
    reference_window,
    silence_status,
    true_state,
)
from ehgo_control.nodes.controller_params import PARAMS, READ_ONLY, change_problem, start_problem
from ehgo_control.nodes.sigma_true import SigmaTrue
from qarm_ros.errors import UserError
from qarm_ros.interface import ARM_JOINTS
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_ros.logs import ThrottledLog, leveled
from qarm_ros.params import declare_all, set_sim_time_default
from qarm_ros.realtime import set_realtime_priority
from qarm_ros.stamps import set_stamp, stamp_to_ns
from qarm_ros.topics import publisher, subscription

SUMMARY = ("The paper's EHGO + backstepping output-feedback controller (positions; mode kalman and the PID's "
           "pid_use_speed also take the servos' speed reading).")


class EhgoControllerNode(Node):
    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("ehgo_controller", namespace=namespace, parameter_overrides=overrides or [])
        self.values = declare_all(self, PARAMS, read_only=READ_ONLY)
        set_sim_time_default(self)
        problem = start_problem(self.values)
        if problem:
            raise UserError(f"ehgo_controller: {problem}")
        self.mode = str(self.values["mode"])
        try:
            self.core = cast("Tunable | None", make_controller(self.mode, self.values))
            warm = getattr(self.core, "warm", None)
            if callable(warm) and (solved := warm()):  # what the loop would stop to solve (skipped periods)
                self.get_logger().info(f"{solved} observer gains and discretisations solved ahead of the loop")
            self.mu = mu_of(self.values)  # the input gains in effect (eq. 3), kept with the parameters
        except (GainError, ValueError) as exc:
            raise UserError(f"ehgo_controller: {exc}") from None
        # computed_torque's model twin, fed with ground_truth (made by make_controller: MuJoCo only for it)
        self.oracle_twin = getattr(self.core, "twin", None) if self.mode == "computed_torque" else None
        self.add_on_set_parameters_callback(self._on_set)
        self.problems = ThrottledLog(self.get_logger())
        self.say = leveled(self.get_logger())
        self.gate = ReferenceGate(self.say, bool(self.values["wait_for_reference"]),
                                  float(self.values["reference_wait_s"]), self.resolve_topic_name("reference"))
        self.watch = StatesWatch()
        self.samples = 0
        self.bridged = 0  # states that never arrived between two samples (controller.bridged_states)
        self.period_ns = round(1e9 / 500.0)  # until arm_info says the arm's control_rate_hz
        self.last_diag_slot = -1
        self._status_counts = 0
        self.last_out: ControlStep | None = None
        self.last_goal: np.ndarray | None = None  # position mode: the goal sent with last_out
        self.position = self.mode == "position"
        self.uses_speed = bool(getattr(self.core, "uses_speed", False))  # its step() takes the speed reading
        self.answers = Answers(self, self.position)
        self.pub_diag = publisher(self, "controller_status")
        self.sigma = (SigmaTrue(publisher(self, "sigma_true"))
                      if self.values["publish_sigma_true"] and not self.position else None)
        if self.mode == "computed_torque" or self.sigma is not None:
            subscription(self, "ground_truth", self._on_ground_truth, latest=self.mode == "computed_torque")
        if self.mode != "computed_torque":
            subscription(self, "joint_states", self._on_joint_states, latest=True)
        subscription(self, "reference", self._on_reference)
        subscription(self, "arm_info", self._on_arm_info)
        self.create_timer(0.05, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        set_realtime_priority(int(self.values["realtime_priority"]))
        self.get_logger().info(f"controller up, mode {self.mode}")

    # -- parameters ------------------------------------------------------------------------
    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        new = {**self.values, **{p.name: p.value for p in params}}
        names = [p.name for p in params]
        reason = change_problem(new, names)
        if reason is None and self.core is not None:
            try:
                self.core.update_gains(new, names)
            except GainError as exc:
                reason = str(exc)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        self.values = new
        self.mu = mu_of(new)
        self.gate.wait_for_reference = bool(new["wait_for_reference"])
        self.gate.reference_wait_s = float(new["reference_wait_s"])
        return SetParametersResult(successful=True)

    # -- inputs ----------------------------------------------------------------------------
    def _reject(self, exc: InputRejected) -> None:
        self.problems(exc.kind, str(exc))

    def _on_arm_info(self, msg: Any) -> None:
        try:
            info = json.loads(msg.data)
            mode = info["clock_mode"]
            rate = float(info.get("control_rate_hz", 1e9 / self.period_ns))
        except (ValueError, KeyError, TypeError, AttributeError):
            self.problems("bad_arm_info", f"arm_info is not a JSON object with clock_mode: {msg.data[:80]!r}")
            return
        if rate > 0:
            self.period_ns = round(1e9 / rate)
        self.gate.learn_clock(str(mode))

    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            window = reference_window(msg)
        except InputRejected as exc:
            self._reject(exc)
            return
        ready = self.gate.add(window)
        if ready is not None:
            self._compute(*ready)

    def _on_ground_truth(self, msg: JointTrajectory) -> None:
        """sigma_true, and computed_torque: the oracle acts on the true state, sample by sample."""
        try:
            truth = true_state(msg)
        except InputRejected as exc:
            self._reject(exc)
            return
        stamp = stamp_to_ns(msg.header.stamp)
        if self.sigma is not None:
            self.sigma.truth(stamp, truth["qdd_mean"], self.mu)
        if self.oracle_twin is not None:
            self.oracle_twin.set_state(truth["q"], truth["qd"])
            self._sample(stamp, truth["q"])

    def _on_joint_states(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        try:
            y = measured_angles(msg)
        except InputRejected as exc:
            self._reject(exc)
            if self.last_out is not None:  # hold the last command
                self._publish(stamp, self.last_out)
            return
        self._sample(stamp, y, measured_speeds(msg) if self.uses_speed else None)

    def _sample(self, stamp: int, y: np.ndarray, speed: np.ndarray | None = None) -> None:
        now = time.monotonic()
        back = self.watch.seen(now)
        if back:
            self.get_logger().info(back)
        ready = self.gate.sample(stamp, y, now, speed)
        if ready is not None:
            self._compute(*ready)

    def _tick(self) -> None:
        now = time.monotonic()
        silence = self.watch.check(now)
        if silence is not None:
            arr, text = silence_status(*silence, self.samples)
            self.say("error" if silence[0] == 2 else "warning", text)
            arr.header.stamp = self.get_clock().now().to_msg()
            self.pub_diag.publish(arr)
        ready = self.gate.check(now)
        if ready is not None:
            self._compute(*ready)

    # -- control ---------------------------------------------------------------------------
    def _compute(self, stamp: int, y: np.ndarray, speed: np.ndarray | None = None) -> None:
        ref = self.gate.reference_for(stamp, y)
        if self.core is None:  # position mode: the servo controls, the goal is the reference
            zeros, nan = np.zeros(len(ARM_JOINTS)), np.full(len(ARM_JOINTS), np.nan)
            out = ControlStep(stamp, zeros, zeros, y - ref.position, nan, y.copy(), nan, nan, False)
            self.last_goal = ref.position
        else:
            if self.last_out is not None:
                self.bridged += bridged_states(stamp - self.last_out.stamp_ns, self.period_ns)
            if self.uses_speed:
                out = cast(SpeedController, self.core).step(stamp, y, ref, speed=speed)
            else:
                out = self.core.step(stamp, y, ref)
        if out.restarted and self.last_out is not None and stamp < self.last_out.stamp_ns:
            self.get_logger().info("time went backwards (sim reset): observer restarted")
            self.gate.restarted(y)
        self.last_out = out
        self.samples += 1
        self._publish(stamp, out)
        slot = int(stamp * 1e-9 * float(self.values["diagnostics_rate_hz"]))
        if slot != self.last_diag_slot:
            self.last_diag_slot = slot
            rejected = self.problems.counts.total()
            arr = loop_status(self.mode, out, self.samples, self.gate.refs.empty, self.gate.stale_reference,
                              self.gate.samples_before_first_reference, dict(self.problems.counts),
                              rejected > self._status_counts, self.bridged, self._tones())
            self._status_counts = rejected
            set_stamp(arr.header.stamp, stamp)
            self.pub_diag.publish(arr)

    def _tones(self) -> list[float | None]:
        tone_hz = getattr(self.core, "tone_hz", None)
        return tone_hz() if callable(tone_hz) else []

    def _publish(self, stamp_ns: int, out: ControlStep) -> None:
        self.answers.publish(stamp_ns, out, self.last_goal)
        if self.sigma is not None:
            self.sigma.sent(stamp_ns, out.u)


def main(argv: list[str] | None = None) -> int:
    return run_node("ehgo_controller", SUMMARY, PARAMS, EhgoControllerNode, argv)


if __name__ == "__main__":
    exit_process(main())
