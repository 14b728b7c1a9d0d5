"""ROS 2 node `qarm_sim`: the twin behind the QArm's hardware interface.

This module holds the node's parameters, its state publishers and their messages; the
parts have a home each: `sim_clock` (lockstep / wall pacing), `sim_commands` (command
topics, validation, counters, watchdog), `sim_services` and `recorder_supervisor`.

Publishes (relative to the namespace, default /qarm):
  joint_states   sensor_msgs/JointState   encoder angles (rad), Dynamixel speed (rad/s),
                                          motor current (A) in effort, as Quanser's driver
  ground_truth   trajectory_msgs/JointTrajectory, one point: true q, qd, the mean qdd and
                                          the mean motor torque of the period ending at the stamp
  pwm_duty       sensor_msgs/JointState   effort = the duty v_k = xi_k u_k applied over the period
                                          ending at the stamp (after clipping at +-1)
  diagnostics    diagnostic_msgs/DiagnosticArray  duty, current, torque, clipping, counters
  robot_markers  visualization_msgs/MarkerArray    the arm, tool, reference and trace (sim_visuals)
  robot_description  std_msgs/String (transient local)  the URDF, qarm_sim/models/qarm.urdf
  /clock         rosgraph_msgs/Clock      sim time, the only time base
Subscribes:
  joint_effort_cmd    sensor_msgs/JointState  PWM mode: effort = u_k, v_k = xi_k u_k; the stamp
                                              is that of the joint state it answers
  joint_position_cmd  std_msgs/Float64MultiArray  position mode, 4 angles in rad
  gripper_cmd         std_msgs/Float64        0 (open) .. 1 (closed)
  led_cmd             std_msgs/Float64MultiArray  RGB 0..1
  disturbance_cmd     sensor_msgs/JointState  per named joint: position = amplitude,
                                              velocity = frequency (Hz), effort = phase (rad)
Services (std_srvs): reset (Trigger, to `reset_pose`), pause (SetBool), step (Trigger,
`step_count` periods while paused).
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from qarm_sim.disturbance import Disturbance
from qarm_sim.recorder_supervisor import PROGRESS_OF, PROGRESS_TOPIC, RecorderSupervisor
from qarm_sim.ros_common import (
    DEFAULT_NAMESPACE,
    REALTIME_HELP,
    UserError,
    declare_all,
    ns_to_stamp,
    reliable_qos,
    run_node,
    set_realtime_priority,
    set_stamp,
)
from qarm_sim.sim_clock import SimClock
from qarm_sim.sim_commands import CommandInterface
from qarm_sim.sim_services import SimServices
from qarm_sim.sim_visuals import RobotVisuals
from qarm_sim.specs import ARM_JOINTS, GRIPPER_JOINT, N_ARM, PAPER_XI
from qarm_sim.twin import QArmTwin, StepTruth, TwinConfig
from qarm_sim.validation import finite_list

PARAMS: dict[str, tuple[Any, str]] = {
    "control_rate_hz": (500.0, "joint_states rate; one control period per step"),
    "physics_rate_hz": (2000.0, "MuJoCo rate, an integer multiple of control_rate_hz"),
    "clock_mode": ("wall", "wall (paced at real_time_factor, like hardware) or lockstep (step when the "
                           "command for the last state arrives; deterministic)"),
    "real_time_factor": (1.0, "wall mode: sim seconds per wall second"),
    "lockstep_timeout_s": (1.0, "lockstep: wall seconds to wait for a command before stepping torque-off"),
    "command_timeout_s": (0.1, "sim seconds without a valid command before the torque goes off"),
    "xi": (list(PAPER_XI), "PWM scaling v_k = xi_k u_k per joint"),
    "joint_modes": (["pwm"] * N_ARM, "per joint: pwm or position"),
    "mass_scale": (1.0, "scale of every link's mass and inertia (model mismatch)"),
    "payload_mass": (0.0, "kg held at the tool point"),
    "coulomb_scale": ([1.0] * N_ARM, "per joint, scale of the model's Coulomb friction (frictionloss)"),
    "viscous_scale": ([1.0] * N_ARM, "per joint, scale of the model's viscous friction (damping)"),
    "encoder_noise_std": (0.0, "rad, Gaussian, before 12-bit quantisation"),
    "seed": (0, "seed of the encoder noise"),
    "command_delay_steps": (0, "control periods between a command's arrival and its application"),
    "initial_pose": ([0.0] * N_ARM, "rad, pose at start and default reset pose"),
    "reset_pose": ([0.0] * N_ARM, "rad, pose the reset service puts the arm in"),
    "disturbance_amplitude": ([0.0] * N_ARM, "delta_k amplitude, units of u"),
    "disturbance_frequency": ([0.75] * N_ARM, "delta_k frequency, Hz"),
    "disturbance_phase": ([0.0] * N_ARM, "delta_k phase, rad"),
    "disturbance_enabled": ([False] * N_ARM, "delta_k on/off per joint"),
    "max_sim_time": (0.0, "pause when sim time reaches this (s); 0 runs forever"),
    "start_paused": (False, "start paused (use the pause/step services)"),
    "diagnostics_rate_hz": (50.0, "diagnostics rate, sim time"),
    "markers_rate_hz": (30.0, "robot_markers rate, sim time; 0 publishes none"),
    "markers_trail_s": (8.0, "sim seconds of reference and tool trace drawn in robot_markers"),
    "publish_clock": (True, "publish sim time on /clock; false for a second arm in the same domain (one clock)"),
    "record": (True, "start a recorder for this namespace (every run is recorded)"),
    "record_dir": ("", "recording folder; empty: runs/<UTC time>_<scenario>/"),
    "record_backpressure": (True, "lockstep: hold while the recorder is over 75 messages behind (its "
                                  "recorder_progress): none is lost to a slow recorder; false to measure the cost"),
    "recorder_nice": (10, "niceness added to the recorder process (0-19): it buffers, the loop does not"),
    "scenario": ("manual", "scenario name, recorded with the run"),
    "step_count": (1, "periods the step service advances"),
    "realtime_priority": (0, REALTIME_HELP),
}
RESTART_ONLY = {
    "control_rate_hz", "physics_rate_hz", "clock_mode", "mass_scale", "payload_mass", "encoder_noise_std",
    "coulomb_scale", "viscous_scale",
    "seed", "command_delay_steps", "initial_pose", "record", "record_dir", "recorder_nice", "scenario", "joint_modes",
    "publish_clock", "realtime_priority", "markers_rate_hz", "markers_trail_s",
}
SUMMARY = "MuJoCo twin of the Quanser QArm with the hardware's topics (PWM and position modes)."


class QArmSimNode(Node):
    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("qarm_sim", namespace=namespace, parameter_overrides=overrides or [])
        declare_all(self, PARAMS, read_only=RESTART_ONLY)
        p = {name: self.get_parameter(name).value for name in PARAMS}
        try:
            self.twin = QArmTwin(TwinConfig.from_params(p))
        except ValueError as exc:
            raise UserError(f"qarm_sim: {exc}") from None
        if not 0 <= int(p["recorder_nice"]) <= 19:
            raise UserError(f"qarm_sim: recorder_nice must be within 0..19, got {p['recorder_nice']}")
        if p["clock_mode"] not in ("lockstep", "wall"):
            raise UserError(f"qarm_sim: clock_mode must be lockstep or wall, got {p['clock_mode']!r}")
        self.p = p
        self.paused = bool(p["start_paused"])
        self.ready = False  # the first state is out (after the recorder matched)
        self.add_on_set_parameters_callback(self._on_set)

        qos = reliable_qos(100)
        self.pub_js = self.create_publisher(JointState, "joint_states", qos)
        self.pub_truth = self.create_publisher(JointTrajectory, "ground_truth", qos)
        self.pub_duty = self.create_publisher(JointState, "pwm_duty", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", qos)
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", qos) if p["publish_clock"] else None
        self.counters = {"commands": 0, "late_commands": 0, "ticks_before_first_command": 0,
                         "missed_commands": 0, "watchdog_trips": 0,
                         "duty_clipped_steps": 0, "torque_off_steps": 0, "steps": 0, "overrun_ticks": 0,
                         "recorder_holds": 0}
        self.recorder_taken: list[int] = [0] * len(PROGRESS_OF)  # what the recorder says it has taken
        if p["record"]:
            self.create_subscription(UInt64MultiArray, PROGRESS_TOPIC, self._on_recorder_progress, reliable_qos(10))
        self.commands = CommandInterface(self, qos)
        self.sim_services = SimServices(self)
        if not float(p["markers_rate_hz"]) >= 0.0 or not float(p["markers_trail_s"]) > 0.0:
            raise UserError(f"qarm_sim: markers_rate_hz must be >= 0 and markers_trail_s > 0, got "
                            f"{p['markers_rate_hz']} and {p['markers_trail_s']}")
        self.visuals = RobotVisuals(self, float(p["markers_rate_hz"]), float(p["markers_trail_s"]),
                                    float(p["control_rate_hz"]))

        # Reused for every publish (publish() serializes at once); only values change.
        self._js = JointState(name=[*ARM_JOINTS, GRIPPER_JOINT])
        self._clock_msg = ClockMsg()
        self._truth = JointTrajectory(joint_names=list(ARM_JOINTS), points=[JointTrajectoryPoint()])
        self._duty = JointState(name=list(ARM_JOINTS))
        self.published = {"joint_states": 0, "ground_truth": 0, "pwm_duty": 0, "diagnostics": 0, "/clock": 0,
                          "robot_markers": 0}
        self.clip_steps = np.zeros(N_ARM, dtype=int)
        self.last_truth: StepTruth | None = None
        self.diag_every = max(1, round(p["control_rate_hz"] / max(p["diagnostics_rate_hz"], 1e-9)))
        self.recorder = RecorderSupervisor(self, p["scenario"], p["record_dir"], int(p["recorder_nice"]))
        self._recorder_due = bool(p["record"])  # started by the first timer tick, once the node is accepted
        self.create_timer(0.05, self._wait_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.sim_clock = SimClock(self)
        set_realtime_priority(int(p["realtime_priority"]))
        self.get_logger().info(
            f"QArm twin up: {p['clock_mode']} clock, {p['control_rate_hz']:g} Hz, "
            f"physics x{self.twin.config.substeps}, modes {p['joint_modes']}"
        )

    # -- configuration ---------------------------------------------------------------------
    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        new = dict(self.p) if hasattr(self, "p") else {}
        for prm in params:
            new[prm.name] = prm.value
        for name in ("xi", "reset_pose", "disturbance_amplitude", "disturbance_frequency", "disturbance_phase"):
            if name in new:
                reason = finite_list(new[name], N_ARM, name)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        if "xi" in new and any(float(v) <= 0 for v in new["xi"]):
            return SetParametersResult(successful=False, reason=f"xi must be > 0 per joint, got {list(new['xi'])}")
        for name in ("real_time_factor", "lockstep_timeout_s", "command_timeout_s"):
            if name in new and not float(new[name]) > 0.0:
                return SetParametersResult(successful=False, reason=f"{name} must be > 0, got {new[name]}")
        if "disturbance_enabled" in new and len(new["disturbance_enabled"]) != N_ARM:
            return SetParametersResult(successful=False, reason=f"disturbance_enabled needs {N_ARM} values")
        if "step_count" in new and int(new["step_count"]) < 1:
            return SetParametersResult(successful=False, reason="step_count must be >= 1")
        try:
            dist = Disturbance.from_params(new) if hasattr(self, "p") else None
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if hasattr(self, "p"):
            self.p = new
            if dist is not None:
                self.twin.config.disturbance = dist
            self.twin.xi = np.asarray(new["xi"], dtype=float)
        return SetParametersResult(successful=True)

    # -- start-up ---------------------------------------------------------------------------
    def _wait_ready(self) -> None:
        if self.ready:
            return
        if self._recorder_due:
            self._recorder_due = False
            self.recorder.start()
            return
        if self.recorder.ready(self.recorded_publishers()):
            self.ready = True
            # The state at t = 0 even while paused: the trajectory and the controller start on
            # it, so the first command is already there when the clock starts.
            self.publish_state()

    def _on_recorder_progress(self, msg: UInt64MultiArray) -> None:
        self.recorder_taken = [int(v) for v in msg.data]
        if self.sim_clock.lockstep:
            self.sim_clock.on_recorder_progress()

    def recorded_publishers(self) -> list[Any]:
        extra = [p for p in (self.pub_clock, self.visuals.pub) if p is not None]
        return [self.pub_js, self.pub_truth, self.pub_duty, self.pub_diag, *extra]

    def close(self) -> None:
        self.recorder.close()

    # -- one control period ------------------------------------------------------------------
    def step_physics(self) -> None:
        self.commands.before_step()
        self.last_truth = self.twin.step()
        self.counters["steps"] += 1
        self.counters["torque_off_steps"] += int(not self.twin.torque_enabled)
        clipped = self.last_truth.duty_clipped
        self.clip_steps += clipped
        self.counters["duty_clipped_steps"] += int(clipped.any())
        self.commands.after_step()

    # -- publishing ------------------------------------------------------------------------
    def publish_state(self, republish: bool = False) -> None:
        now = self.twin.time_ns
        reading = self.twin.measure()
        js = self._js
        set_stamp(js.header.stamp, now)
        js.position = [*reading.position.tolist(), self.commands.gripper]
        js.velocity = [*reading.velocity.tolist(), 0.0]
        js.effort = [*reading.current.tolist(), 0.0]
        self.pub_js.publish(js)  # first: it is what the controller waits for
        if self.pub_clock is not None:
            set_stamp(self._clock_msg.clock, now)
            self.pub_clock.publish(self._clock_msg)
            self.published["/clock"] += 1
        self.published["joint_states"] += 1
        if republish:
            return
        self._publish_truth(now)
        self.published["robot_markers"] += self.visuals.after_state(self.counters["steps"], now, self.twin.q)
        if self.counters["steps"] % self.diag_every == 0:
            self.publish_diagnostics(ns_to_stamp(now))

    def _publish_truth(self, now: int) -> None:
        tr = self.last_truth
        msg = self._truth
        set_stamp(msg.header.stamp, now)
        pt = msg.points[0]
        if tr is None or tr.stamp_ns != now:
            pt.positions, pt.velocities = self.twin.q.tolist(), self.twin.qd.tolist()
            pt.accelerations, pt.effort = [0.0] * N_ARM, [0.0] * N_ARM
        else:
            pt.positions, pt.velocities = tr.position.tolist(), tr.velocity.tolist()
            pt.accelerations, pt.effort = tr.acceleration.tolist(), tr.torque.tolist()
        self.pub_truth.publish(msg)
        self.published["ground_truth"] += 1
        duty = self._duty
        set_stamp(duty.header.stamp, now)
        duty.effort = tr.duty.tolist() if tr is not None and tr.stamp_ns == now else [0.0] * N_ARM
        self.pub_duty.publish(duty)
        self.published["pwm_duty"] += 1

    def publish_diagnostics(self, stamp: Any) -> None:
        tr = self.last_truth
        arr = DiagnosticArray()
        arr.header.stamp = stamp
        for k, joint in enumerate(ARM_JOINTS):
            st = DiagnosticStatus(name=f"qarm_sim: {joint}", hardware_id="qarm_twin")
            duty = tr.duty[k] if tr else 0.0
            clipped = bool(tr.duty_clipped[k]) if tr else False
            st.level = DiagnosticStatus.WARN if clipped else DiagnosticStatus.OK
            st.message = "duty clipped at +-1" if clipped else ("ok" if self.twin.torque_enabled else "torque off")
            st.values = [
                KeyValue(key="mode", value=self.twin.config.modes[k]),
                KeyValue(key="pwm_duty", value=f"{duty:.6f}"),
                KeyValue(key="current_A", value=f"{tr.current[k] if tr else 0.0:.6f}"),
                KeyValue(key="torque_Nm", value=f"{tr.torque[k] if tr else 0.0:.6f}"),
                KeyValue(key="disturbance", value=f"{tr.disturbance[k] if tr else 0.0:.6f}"),
                KeyValue(key="duty_clipped_steps", value=str(int(self.clip_steps[k]))),
            ]
            arr.status.append(st)
        self.published["diagnostics"] += 1
        summary = DiagnosticStatus(name="qarm_sim: interface", hardware_id="qarm_twin", level=DiagnosticStatus.OK)
        summary.message = "torque on" if self.twin.torque_enabled else "torque off (watchdog)"
        values = {**self.counters, **{f"published_{k}": v for k, v in self.published.items()}}
        values.update({f"rejected_{k}": v for k, v in self.commands.problems.counts.items()})
        values["sim_time"] = f"{self.twin.time:.6f}"
        values["led_rgb"] = ",".join(f"{v:.3f}" for v in self.commands.led)
        summary.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status.append(summary)
        self.pub_diag.publish(arr)


def main(argv: list[str] | None = None) -> int:
    return run_node("qarm_sim", SUMMARY, PARAMS, QArmSimNode, argv)


if __name__ == "__main__":
    sys.exit(main())
