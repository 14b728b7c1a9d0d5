"""ROS 2 node `qarm_sim`: the twin behind the QArm's hardware interface.

Publishes (relative to the namespace, default /qarm):
  joint_states   sensor_msgs/JointState   encoder angles (rad), Dynamixel speed (rad/s),
                                          motor current (A) in effort, as Quanser's driver
  ground_truth   trajectory_msgs/JointTrajectory, one point: true q, qd, the mean qdd and
                                          the mean motor torque of the period ending at the stamp
  diagnostics    diagnostic_msgs/DiagnosticArray  duty, current, torque, clipping, counters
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

import math
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from qarm_sim.disturbance import Disturbance
from qarm_sim.ros_common import (
    DEFAULT_NAMESPACE,
    ThrottledLog,
    UserError,
    declare_all,
    finite_list,
    ns_to_stamp,
    reliable_qos,
    run_node,
    set_stamp,
    stamp_to_ns,
)
from qarm_sim.specs import ARM_JOINTS, GRIPPER_JOINT, JOINT_LOWER, JOINT_UPPER, N_ARM, PAPER_XI
from qarm_sim.twin import QArmTwin, StepTruth, TwinConfig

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
    "record": (True, "start a recorder for this namespace (every run is recorded)"),
    "record_dir": ("", "recording folder; empty: runs/<UTC time>_<scenario>/"),
    "recorder_nice": (10, "niceness added to the recorder process (0-19): it buffers, the loop does not"),
    "scenario": ("manual", "scenario name, recorded with the run"),
    "step_count": (1, "periods the step service advances"),
}
RESTART_ONLY = {
    "control_rate_hz", "physics_rate_hz", "clock_mode", "mass_scale", "payload_mass", "encoder_noise_std",
    "seed", "command_delay_steps", "initial_pose", "record", "record_dir", "recorder_nice", "scenario", "joint_modes",
}
SUMMARY = "MuJoCo twin of the Quanser QArm with the hardware's topics (PWM and position modes)."


class QArmSimNode(Node):
    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("qarm_sim", namespace=namespace, parameter_overrides=overrides or [])
        declare_all(self, PARAMS)
        p = {name: self.get_parameter(name).value for name in PARAMS}
        self.problems = ThrottledLog(self.get_logger())
        try:
            self.twin = QArmTwin(self._twin_config(p))
        except ValueError as exc:
            raise UserError(f"qarm_sim: {exc}") from None
        if not 0 <= int(p["recorder_nice"]) <= 19:
            raise UserError(f"qarm_sim: recorder_nice must be within 0..19, got {p['recorder_nice']}")
        if p["clock_mode"] not in ("lockstep", "wall"):
            raise UserError(f"qarm_sim: clock_mode must be lockstep or wall, got {p['clock_mode']!r}")
        self.p = p
        self.lockstep = p["clock_mode"] == "lockstep"
        self.paused = bool(p["start_paused"])
        self.add_on_set_parameters_callback(self._on_set)

        qos = reliable_qos(100)
        self.pub_js = self.create_publisher(JointState, "joint_states", qos)
        self.pub_truth = self.create_publisher(JointTrajectory, "ground_truth", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", qos)
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", qos)
        self.sub_effort = self.create_subscription(JointState, "joint_effort_cmd", self._on_effort, qos)
        self.create_subscription(Float64MultiArray, "joint_position_cmd", self._on_position, qos)
        self.create_subscription(Float64, "gripper_cmd", self._on_gripper, qos)
        self.create_subscription(Float64MultiArray, "led_cmd", self._on_led, qos)
        self.create_subscription(JointState, "disturbance_cmd", self._on_disturbance, qos)
        self.create_service(Trigger, "reset", self._srv_reset)
        self.create_service(SetBool, "pause", self._srv_pause)
        self.create_service(Trigger, "step", self._srv_step)

        # Reused for every publish (publish() serializes at once); only values change.
        self._js = JointState(name=[*ARM_JOINTS, GRIPPER_JOINT])
        self._clock_msg = ClockMsg()
        self._truth = JointTrajectory(joint_names=list(ARM_JOINTS), points=[JointTrajectoryPoint()])
        self.published = {"joint_states": 0, "ground_truth": 0, "diagnostics": 0, "/clock": 0}
        self.counters = {"commands": 0, "late_commands": 0, "ticks_before_first_command": 0,
                         "missed_commands": 0, "watchdog_trips": 0,
                         "duty_clipped_steps": 0, "steps": 0, "overrun_ticks": 0}
        self.clip_steps = np.zeros(N_ARM, dtype=int)
        self.gripper = 0.0
        self.gripper_goal = 0.0
        self.led = [0.0, 0.0, 0.0]
        self.last_cmd_stamp: int | None = None
        self.last_valid_cmd_time = 0  # sim ns
        self.torque_off_reported = False
        self.got_first_command = False
        self.waiting_since = time.monotonic()
        self.last_truth: StepTruth | None = None
        self.diag_every = max(1, round(p["control_rate_hz"] / max(p["diagnostics_rate_hz"], 1e-9)))
        self.recorder: subprocess.Popen[bytes] | None = None
        self._recorder_due = bool(p["record"])  # started by the first timer tick, once the node is accepted
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._ready = False
        self._end_reported = False
        self.create_timer(0.05, self._wait_ready, clock=steady)
        if self.lockstep:
            self.create_timer(0.1, self._lockstep_watch, clock=steady)
        else:
            self.tick_period = 1.0 / (p["control_rate_hz"] * p["real_time_factor"])
            self.last_tick = math.nan
            self.wall_timer = self.create_timer(self.tick_period, self._wall_tick, clock=steady)
        self.get_logger().info(
            f"QArm twin up: {p['clock_mode']} clock, {p['control_rate_hz']:g} Hz, "
            f"physics x{self.twin.config.substeps}, modes {p['joint_modes']}"
        )

    # -- configuration ---------------------------------------------------------------------
    @staticmethod
    def _disturbance(p: dict[str, Any]) -> Disturbance:
        return Disturbance(
            amplitude=[float(v) for v in p["disturbance_amplitude"]],
            frequency=[float(v) for v in p["disturbance_frequency"]],
            phase=[float(v) for v in p["disturbance_phase"]],
            enabled=[bool(v) for v in p["disturbance_enabled"]],
        )

    def _twin_config(self, p: dict[str, Any]) -> TwinConfig:
        return TwinConfig(
            control_rate_hz=float(p["control_rate_hz"]),
            physics_rate_hz=float(p["physics_rate_hz"]),
            xi=[float(v) for v in p["xi"]],
            modes=list(p["joint_modes"]),
            mass_scale=float(p["mass_scale"]),
            payload_mass=float(p["payload_mass"]),
            encoder_noise_std=float(p["encoder_noise_std"]),
            seed=int(p["seed"]),
            command_delay_steps=int(p["command_delay_steps"]),
            initial_pose=[float(v) for v in p["initial_pose"]],
            disturbance=self._disturbance(p),
        )

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        new = dict(self.p) if hasattr(self, "p") else {}
        for prm in params:
            if prm.name in RESTART_ONLY and hasattr(self, "p"):
                return SetParametersResult(successful=False, reason=f"{prm.name} can only be set at start-up")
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
            dist = self._disturbance(new) if hasattr(self, "p") else None
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if hasattr(self, "p"):
            self.p = new
            if dist is not None:
                self.twin.config.disturbance = dist
            self.twin.xi = np.asarray(new["xi"], dtype=float)
        return SetParametersResult(successful=True)

    # -- recorder --------------------------------------------------------------------------
    def _start_recorder(self) -> None:
        ns = self.get_namespace()
        cmd = [
            sys.executable, "-m", "ehgo_control.experiment.recorder_node", "--ros-args",
            "-r", f"__ns:={ns}", "-p", f"scenario:={self.p['scenario']}", "-p", f"parent_pid:={os.getpid()}",
        ]
        if self.p["record_dir"]:
            cmd += ["-p", f"output_dir:={self.p['record_dir']}"]
        nice = int(self.p["recorder_nice"])
        lower = (lambda: os.nice(nice)) if nice else None  # runs in the child, before exec
        self.recorder = subprocess.Popen(cmd, start_new_session=False, preexec_fn=lower)
        self.get_logger().info(f"recorder started (pid {self.recorder.pid})")

    def _recorder_ready(self) -> bool:
        if self.recorder is None:
            return True
        if self.recorder.poll() is not None:
            self.get_logger().error(f"recorder exited with code {self.recorder.returncode}; running unrecorded")
            self.recorder = None
            return True
        # Every topic the sim publishes, or its first messages could go unrecorded.
        for pub in (self.pub_js, self.pub_truth, self.pub_diag, self.pub_clock):
            infos = self.get_subscriptions_info_by_topic(pub.topic_name)
            if not any(i.node_name == "recorder" for i in infos):
                return False
        return True

    def _wait_ready(self) -> None:
        if self._ready:
            return
        if self._recorder_due:
            self._recorder_due = False
            self._start_recorder()
            return
        if self._recorder_ready():
            self._ready = True
            # The state at t = 0 even while paused: the trajectory and the controller start on
            # it, so the first command is already there when the clock starts.
            self._publish_state()

    def close(self) -> None:
        if self.recorder is not None and self.recorder.poll() is None:
            self.recorder.send_signal(2)
            try:
                self.recorder.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.recorder.kill()

    # -- commands --------------------------------------------------------------------------
    def _on_effort(self, msg: JointState) -> None:
        if len(msg.effort) != len(msg.name):
            self.problems("bad_length", f"joint_effort_cmd: {len(msg.name)} names but {len(msg.effort)} efforts")
            return
        if not all(math.isfinite(v) for v in msg.effort):
            self.problems("not_finite", f"joint_effort_cmd: non-finite effort {list(msg.effort)}")
            return
        u = np.full(N_ARM, np.nan)
        for name, value in zip(msg.name, msg.effort, strict=True):
            if name not in ARM_JOINTS:
                self.problems("unknown_joint", f"joint_effort_cmd: unknown joint {name!r}")
                return
            u[ARM_JOINTS.index(name)] = value
        pwm = ~self.twin.position_mask
        if np.isnan(u[pwm]).any():
            missing = [j for j, m, v in zip(ARM_JOINTS, pwm, u, strict=True) if m and math.isnan(v)]
            self.problems("missing_joint", f"joint_effort_cmd: no value for {missing}")
            return
        u = np.where(pwm, u, 0.0)
        stamp = stamp_to_ns(msg.header.stamp)
        if self.lockstep and stamp != self.twin.time_ns:
            self.problems("stale_command", "joint_effort_cmd answers an older state; ignored")
            return
        self._accept(stamp)
        self.twin.set_u(u)
        if self.lockstep and stamp == self.twin.time_ns:
            self._advance()

    def _on_position(self, msg: Float64MultiArray) -> None:
        reason = finite_list(msg.data, N_ARM, "joint_position_cmd")
        if reason:
            self.problems("bad_position_cmd", reason)
            return
        goal = np.clip(np.asarray(msg.data, dtype=float), JOINT_LOWER, JOINT_UPPER)
        if not np.array_equal(goal, np.asarray(msg.data)):
            self.problems("position_clipped", "joint_position_cmd: goal clipped to the joint limits")
        self._accept(self.twin.time_ns)
        self.twin.set_position_goal(goal)
        if self.lockstep and all(m == "position" for m in self.twin.config.modes):
            self._advance()

    def _accept(self, stamp: int) -> None:
        self.counters["commands"] += 1
        self.last_cmd_stamp = stamp
        self.last_valid_cmd_time = self.twin.time_ns
        self.got_first_command = True
        if self.torque_off_reported:
            self.get_logger().info("valid commands again: torque on")
            self.torque_off_reported = False

    def _on_gripper(self, msg: Float64) -> None:
        if not math.isfinite(msg.data):
            self.problems("bad_gripper_cmd", f"gripper_cmd: {msg.data}")
            return
        self.gripper_goal = min(1.0, max(0.0, msg.data)) * math.radians(175.0)

    def _on_led(self, msg: Float64MultiArray) -> None:
        reason = finite_list(msg.data, 3, "led_cmd")
        if reason:
            self.problems("bad_led_cmd", reason)
            return
        self.led = [min(1.0, max(0.0, v)) for v in msg.data]

    def _on_disturbance(self, msg: JointState) -> None:
        p = dict(self.p)
        lists = {k: list(p[k]) for k in ("disturbance_amplitude", "disturbance_frequency", "disturbance_phase")}
        enabled = list(p["disturbance_enabled"])
        for i, name in enumerate(msg.name):
            if name not in ARM_JOINTS:
                self.problems("unknown_joint", f"disturbance_cmd: unknown joint {name!r}")
                return
            k = ARM_JOINTS.index(name)
            for key, arr in (("disturbance_amplitude", msg.position), ("disturbance_frequency", msg.velocity),
                             ("disturbance_phase", msg.effort)):
                if i < len(arr):
                    lists[key][k] = float(arr[i])
            enabled[k] = True
        params = [Parameter(k, value=v) for k, v in lists.items()] + [Parameter("disturbance_enabled", value=enabled)]
        result = self.set_parameters_atomically(params)
        if not result.successful:
            self.problems("bad_disturbance_cmd", f"disturbance_cmd refused: {result.reason}")

    # -- services --------------------------------------------------------------------------
    def _srv_reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        pose = np.asarray(self.p["reset_pose"], dtype=float)
        self.twin.reset(pose)
        self.last_valid_cmd_time = 0
        res.success, res.message = True, f"reset to {pose.tolist()} at t = 0"
        self._publish_state()
        return res

    def _srv_pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        self.paused = bool(req.data)
        res.success, res.message = True, "paused" if self.paused else "running"
        if not self.paused and self.lockstep:
            self._publish_state()
        return res

    def _srv_step(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if not self.paused:
            res.success, res.message = False, "step works only while paused"
            return res
        for _ in range(int(self.p["step_count"])):
            self._step_physics()
        self._publish_state()
        res.success, res.message = True, f"t = {self.twin.time:.3f} s"
        return res

    # -- stepping --------------------------------------------------------------------------
    def _at_end(self) -> bool:
        end = float(self.p["max_sim_time"])
        return end > 0.0 and self.twin.time >= end - 1e-12

    def _step_physics(self) -> None:
        timeout_ns = int(float(self.p["command_timeout_s"]) * 1e9)
        if self.twin.time_ns - self.last_valid_cmd_time > timeout_ns and self.twin.torque_enabled:
            self.twin.torque_off()
            self.counters["watchdog_trips"] += 1
            if not self.torque_off_reported:
                self.get_logger().warning(
                    f"no valid command for {self.p['command_timeout_s']} s of sim time: torque off (zero duty)"
                )
                self.torque_off_reported = True
        self.last_truth = self.twin.step()
        self.counters["steps"] += 1
        clipped = self.last_truth.duty_clipped
        self.clip_steps += clipped
        self.counters["duty_clipped_steps"] += int(clipped.any())
        rate = math.radians(175.0) * 2.0 / self.twin.config.control_rate_hz
        self.gripper += max(-rate, min(rate, self.gripper_goal - self.gripper))

    def _advance(self) -> None:
        if self.paused or self._at_end() or not self._ready:
            return
        self._step_physics()
        self._publish_state()
        self.waiting_since = time.monotonic()

    def _report_end(self) -> bool:
        """At max_sim_time: publish final diagnostics once (the counts a recorder must match)."""
        if not self._at_end():
            return False
        if not self._end_reported:
            self._end_reported = True
            self._publish_diagnostics(ns_to_stamp(self.twin.time_ns))
            self.get_logger().info(f"reached max_sim_time = {self.p['max_sim_time']} s: paused")
        return True

    def _lockstep_watch(self) -> None:
        """Republish a state nobody answered; after the timeout, step torque-off."""
        if self._report_end() or not self._ready or self.paused:
            return
        waited = time.monotonic() - self.waiting_since
        if self.got_first_command and waited > float(self.p["lockstep_timeout_s"]):
            self.counters["missed_commands"] += 1
            self.problems("lockstep_timeout", "no command for the last state within lockstep_timeout_s")
            self.twin.torque_off()
            self._step_physics()
            self._publish_state()
            self.waiting_since = time.monotonic()
        elif waited > 0.2:
            self._publish_state(republish=True)

    def _take_waiting_commands(self) -> None:
        """Handle commands already received but not yet dispatched.

        rclpy's executor runs a ready timer before a ready subscription, so a command that
        arrived in time would otherwise be applied one period late.
        """
        sub = self.sub_effort
        with sub.handle:
            while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                self._on_effort(taken[0])

    def _wall_tick(self) -> None:
        if self._report_end() or not self._ready or self.paused:
            return
        now = time.monotonic()
        if now - self.last_tick > 1.5 * self.tick_period:
            # This tick is late (the sim itself was not scheduled): restart the period from now
            # rather than catch up, so the controller still gets a whole period to answer, as
            # on the hardware's clocked loop. Sim time stays exact; wall time slips.
            self.counters["overrun_ticks"] += 1
            self.wall_timer.reset()
        self.last_tick = now
        if self.last_cmd_stamp != self.twin.time_ns:
            self._take_waiting_commands()
        if self.last_cmd_stamp != self.twin.time_ns:
            # Before the first command the controller is not running yet: counted apart.
            self.counters["late_commands" if self.got_first_command else "ticks_before_first_command"] += 1
        self._step_physics()
        self._publish_state()

    # -- publishing ------------------------------------------------------------------------
    def _publish_state(self, republish: bool = False) -> None:
        now = self.twin.time_ns
        reading = self.twin.measure()
        js = self._js
        set_stamp(js.header.stamp, now)
        js.position = [*reading.position.tolist(), self.gripper]
        js.velocity = [*reading.velocity.tolist(), 0.0]
        js.effort = [*reading.current.tolist(), 0.0]
        self.pub_js.publish(js)  # first: it is what the controller waits for
        set_stamp(self._clock_msg.clock, now)
        self.pub_clock.publish(self._clock_msg)
        self.published["/clock"] += 1
        self.published["joint_states"] += 1
        if republish:
            return
        self._publish_truth(now)
        if self.counters["steps"] % self.diag_every == 0:
            self._publish_diagnostics(ns_to_stamp(now))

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

    def _publish_diagnostics(self, stamp: Any) -> None:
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
        values.update({f"rejected_{k}": v for k, v in self.problems.counts.items()})
        values["sim_time"] = f"{self.twin.time:.6f}"
        values["led_rgb"] = ",".join(f"{v:.3f}" for v in self.led)
        summary.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status.append(summary)
        self.pub_diag.publish(arr)


def main(argv: list[str] | None = None) -> int:
    return run_node("qarm_sim", SUMMARY, PARAMS, QArmSimNode, argv)


if __name__ == "__main__":
    sys.exit(main())
