"""ROS 2 node `ehgo_controller`: the paper's output-feedback controller on measured angles only.

Subscribes (relative names, default namespace /qarm):
  joint_states   sensor_msgs/JointState: only `position` is read, matched by joint name
  reference      trajectory_msgs/JointTrajectory windows from the trajectory node
Publishes, one of each per joint state, stamped with that state's stamp:
  joint_effort_cmd  sensor_msgs/JointState: effort = u_k after eq. (19)
  observer_state    sensor_msgs/JointState: position = eta1_hat (rad), velocity = eta2_hat
                    (rad/s), effort = sigma_hat (rad/s^2), eqs. (16)-(18)
  controller_state  trajectory_msgs/JointTrajectory, one point: positions = e1 (rad),
                    velocities = e2 (rad/s), accelerations = Gamma_k before saturation,
                    effort = u_k sent
  sigma_true        sensor_msgs/JointState, on the twin only (publish_sigma_true): effort = the
                    true sigma (eq. 3) of the period ending at the stamp, from ground_truth's
                    mean acceleration and the u sent for the period; for display, the law never
                    reads it
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ehgo_control.baselines import PidController
from ehgo_control.controller import ControlStep, EhgoController, Reference
from ehgo_control.controllers import MODES, make_controller, oracle_config
from ehgo_control.gains import GainError
from ehgo_control.observer import HOLDS, sigma_of
from ehgo_control.reference_buffer import ReferenceBuffer, window_from_msg
from ehgo_control.ros_params import (
    changed_joints,
    default_gain_params,
    default_pid_params,
    pid_gains_from,
)
from qarm_sim.ros_common import (
    DEFAULT_NAMESPACE,
    REALTIME_HELP,
    ThrottledLog,
    UserError,
    answer_qos,
    declare_all,
    reliable_qos,
    run_node,
    set_realtime_priority,
    set_stamp,
    stamp_to_ns,
)
from qarm_sim.specs import ARM_JOINTS, N_ARM, PAPER_XI
from qarm_sim.twin import QArmTwin

PARAMS: dict[str, tuple[Any, str]] = {
    "mode": ("ehgo", "ehgo (eqs. 11, 16-19); baselines: no_sigma (sigma_hat = 0 in eq. 11), pid, "
                     "computed_torque (oracle: exact model and true state from ground_truth), position "
                     "(Dynamixel position mode: publishes joint_position_cmd)"),
    "observer_hold": ("foh", "y between samples in the exact discretisation: foh (linear) or zoh (held)"),
    "wait_for_reference": (False, "always defer a sample until a reference covering its stamp arrives; the "
                                  "controller also does so whenever it learns that the sim runs in lockstep"),
    "reference_wait_s": (0.5, "wall seconds to wait for the reference before holding"),
    "diagnostics_rate_hz": (10.0, "rate (in sample time) of controller_status"),
    "publish_sigma_true": (True, "on the twin, publish sigma_true from ground_truth next to sigma_hat "
                                 "(display only; nothing is published where ground_truth is absent)"),
    "realtime_priority": (0, REALTIME_HELP),
    **default_gain_params(),
    **default_pid_params(),
    "oracle_mass_scale": (1.0, "computed_torque: the twin's mass_scale (the oracle knows it)"),
    "oracle_payload_mass": (0.0, "computed_torque: the twin's payload_mass"),
    "oracle_xi": (list(PAPER_XI), "computed_torque: the twin's xi"),
    "oracle_coulomb_scale": ([1.0] * N_ARM, "computed_torque: the twin's coulomb_scale"),
    "oracle_viscous_scale": ([1.0] * N_ARM, "computed_torque: the twin's viscous_scale"),
    "oracle_disturbance_amplitude": ([0.0] * N_ARM, "computed_torque: the known disturbance"),
    "oracle_disturbance_frequency": ([0.75] * N_ARM, "computed_torque: the known disturbance"),
    "oracle_disturbance_phase": ([0.0] * N_ARM, "computed_torque: the known disturbance"),
    "oracle_disturbance_enabled": ([False] * N_ARM, "computed_torque: the known disturbance"),
}
STATES_WARN_S, STATES_ERROR_S = 1.0, 5.0  # wall seconds without joint_states before WARN, ERROR
WALL_REFERENCE_WAIT_S = 0.04  # on the wall clock, the longest a sample waits for its reference
SUMMARY = "The paper's EHGO + backstepping output-feedback controller (positions only)."


def mu_of(values: dict[str, Any]) -> np.ndarray:
    """Each arm joint's mu from the node's parameter values."""
    return np.array([float(values[f"{j}.mu"]) for j in ARM_JOINTS])


def set_sim_time_default(node: Node) -> None:
    """use_sim_time defaults to true for every node but the sim (a -p or file still wins)."""
    if "use_sim_time" not in getattr(node, "_parameter_overrides", {}):
        node.set_parameters([Parameter("use_sim_time", value=True)])


class EhgoControllerNode(Node):
    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("ehgo_controller", namespace=namespace, parameter_overrides=overrides or [])
        declare_all(self, PARAMS, read_only=("mode", "observer_hold", "realtime_priority", "publish_sigma_true"))
        set_sim_time_default(self)
        self.values = {n: self.get_parameter(n).value for n in PARAMS}
        self.mode = self.values["mode"]
        if self.mode not in MODES:
            raise UserError(f"ehgo_controller: mode must be one of {MODES}, got {self.mode!r}")
        if self.values["observer_hold"] not in HOLDS:
            raise UserError(f"ehgo_controller: observer_hold must be one of {HOLDS}")
        try:
            self.core = self._make_core()
        except (GainError, ValueError) as exc:
            raise UserError(f"ehgo_controller: {exc}") from None
        self.add_on_set_parameters_callback(self._on_set)
        self.problems = ThrottledLog(self.get_logger())
        self.refs = ReferenceBuffer()
        self.hold_ref: Reference | None = None
        self.pending: tuple[int, np.ndarray, float] | None = None
        self.wait_disabled = False
        self.sim_clock_mode: str | None = None  # the sim's clock_mode once asked ("lockstep" or "wall")
        self.samples_before_first_reference = 0
        self._said: set[str] = set()
        self._status_counts = 0
        self.last_state_wall: float | None = None  # when the last joint_states sample came (monotonic)
        self.silence = 0  # 0 states arriving, 1 WARN (STATES_WARN_S without), 2 ERROR (STATES_ERROR_S)
        self.stale_reference = False  # the trajectory went silent: the last point is held
        self.last_out: ControlStep | None = None
        qos, out = reliable_qos(100), answer_qos()
        if self.mode == "position":
            self.pub_pos = self.create_publisher(Float64MultiArray, "joint_position_cmd", out)
        else:
            self.pub_cmd = self.create_publisher(JointState, "joint_effort_cmd", out)
        self.pub_obs = self.create_publisher(JointState, "observer_state", out)
        self.pub_state = self.create_publisher(JointTrajectory, "controller_state", out)
        self.pub_diag = self.create_publisher(DiagnosticArray, "controller_status", qos)
        self.samples = 0
        self.last_diag_slot = -1
        # Reused for every publish (publish() serializes at once); only values change.
        self._cmd = JointState(name=list(ARM_JOINTS))
        self._obs = JointState(name=list(ARM_JOINTS))
        self._state = JointTrajectory(joint_names=list(ARM_JOINTS), points=[JointTrajectoryPoint()])
        self.sent_u: dict[int, np.ndarray] = {}  # stamp -> u sent, the last few, for sigma_true
        self.mu = mu_of(self.values)  # the input gains in effect (eq. 3), kept with the parameters
        self.pub_sigma = (self.create_publisher(JointState, "sigma_true", out)
                          if self.values["publish_sigma_true"] and self.mode != "position" else None)
        self._sigma = JointState(name=list(ARM_JOINTS))
        if self.mode == "computed_torque" or self.pub_sigma is not None:
            self.create_subscription(JointTrajectory, "ground_truth", self._on_ground_truth, qos)
        if self.mode != "computed_torque":
            self.create_subscription(JointState, "joint_states", self._on_joint_states, qos)
        self.create_subscription(JointTrajectory, "reference", self._on_reference, qos)
        self._sim_params = self.create_client(GetParameters, "qarm_sim/get_parameters")
        self._sim_query: Any = None
        self.create_timer(0.05, self._check_pending, clock=Clock(clock_type=ClockType.STEADY_TIME))
        set_realtime_priority(int(self.values["realtime_priority"]))
        self.get_logger().info(f"controller up, mode {self.mode}")

    def _make_core(self) -> Any:
        if self.mode == "computed_torque":
            self.oracle_twin = QArmTwin(oracle_config(self.values))
        return make_controller(self.mode, self.values, getattr(self, "oracle_twin", None))

    # -- parameters ------------------------------------------------------------------------
    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        new = dict(self.values)
        for prm in params:
            new[prm.name] = prm.value
        if float(new["reference_wait_s"]) < 0.0:
            return SetParametersResult(successful=False, reason="reference_wait_s must be >= 0")
        if not float(new["diagnostics_rate_hz"]) > 0.0:
            return SetParametersResult(successful=False, reason="diagnostics_rate_hz must be > 0")
        names = [p.name for p in params]
        try:
            changes = changed_joints(new, names)
            pid = pid_gains_from(new) if self.mode == "pid" else None
        except GainError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if isinstance(self.core, EhgoController):
            for k, g in changes.items():
                self.core.set_gains(k, g)
        elif isinstance(self.core, PidController) and pid is not None:
            for k, joint in enumerate(ARM_JOINTS):
                if any(n.startswith(f"{joint}.") for n in names):
                    self.core.gains[k] = pid[k]
        self.values = new
        self.mu = mu_of(new)
        return SetParametersResult(successful=True)

    # -- inputs ----------------------------------------------------------------------------
    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            order = [list(msg.joint_names).index(j) for j in ARM_JOINTS]
        except ValueError:
            self.problems("bad_reference", f"reference lacks a joint of {ARM_JOINTS}: {list(msg.joint_names)}")
            return
        if not msg.points or any(len(p.positions) != len(msg.joint_names) for p in msg.points):
            self.problems("bad_reference", "reference has no points or wrong-length positions")
            return
        window = window_from_msg(msg, order)
        if not (np.isfinite(window.position).all() and np.isfinite(window.velocity).all()
                and np.isfinite(window.acceleration).all()):
            self.problems("bad_reference", "reference holds a non-finite value")
            return
        self.refs.add(window)
        if self.pending is not None and self.refs.covers(self.pending[0]):
            stamp, y, _ = self.pending
            self.pending = None
            self._compute(stamp, y)

    def _on_ground_truth(self, msg: JointTrajectory) -> None:
        """computed_torque: the oracle acts on the true state, sample by sample; sigma_true."""
        try:
            order = [list(msg.joint_names).index(j) for j in ARM_JOINTS]
            pt = msg.points[0]
            q = np.array([pt.positions[i] for i in order])
            qd = np.array([pt.velocities[i] for i in order])
            qdd = np.array([pt.accelerations[i] for i in order])
        except (ValueError, IndexError):
            self.problems("bad_ground_truth", "ground_truth lacks an arm joint")
            return
        stamp = stamp_to_ns(msg.header.stamp)
        if self.pub_sigma is not None:
            self._publish_sigma_true(stamp, qdd)
        if self.mode == "computed_torque":
            self.oracle_twin.set_state(q, qd)
            self._sample(stamp, q)

    def _publish_sigma_true(self, stamp: int, qdd: np.ndarray) -> None:
        """sigma (eq. 3) over the period ending at `stamp`, under the u sent at the sample before."""
        before = [s for s in self.sent_u if s < stamp]
        if not before or self.pub_sigma is None:
            return
        u = self.sent_u[max(before)]
        msg = self._sigma
        set_stamp(msg.header.stamp, stamp)
        msg.effort = sigma_of(qdd, u, self.mu).tolist()
        self.pub_sigma.publish(msg)

    def _on_joint_states(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        y = self._positions(msg)
        if y is None:
            self._hold_output(stamp)
            return
        self._sample(stamp, y)

    def _sample(self, stamp: int, y: np.ndarray) -> None:
        """Compute now, or defer until a reference covering `stamp` arrives (wait_for_reference)."""
        now = time.monotonic()
        if self.silence and self.last_state_wall is not None:
            self.get_logger().info(f"joint_states are back after {now - self.last_state_wall:.1f} s")
            self.silence = 0
        self.last_state_wall = now
        if self.refs.covers(stamp) or not self._should_wait() or self.stale_reference:
            self._compute(stamp, y)
        else:  # the newest sample waits; the wait is timed from the first one that had to
            self.pending = (stamp, y, self.pending[2] if self.pending is not None else now)
            self._check_pending()

    def _should_wait(self) -> bool:
        """Wait when told to, and in lockstep (or until the sim's clock mode is known)."""
        if self.wait_disabled:
            return False
        return bool(self.values["wait_for_reference"]) or self.sim_clock_mode != "wall"

    def _say_once(self, key: str, text: str) -> None:
        if key not in self._said:
            self._said.add(key)
            self.get_logger().info(text)

    def _ask_sim_clock(self) -> None:
        """Learn the sim's clock_mode from its parameter service (once)."""
        if self.sim_clock_mode is not None:
            return
        if self._sim_query is None:
            if self._sim_params.service_is_ready():
                self._sim_query = self._sim_params.call_async(GetParameters.Request(names=["clock_mode"]))
            return
        if self._sim_query.done():
            result = self._sim_query.result()
            values = [v.string_value for v in result.values] if result is not None else []
            self.sim_clock_mode = "lockstep" if values == ["lockstep"] else "wall"
            self.destroy_client(self._sim_params)  # asked once: one entity less for the executor
            if self.sim_clock_mode == "lockstep":
                self._say_once("lockstep", "the sim runs in lockstep: each sample waits for its reference")

    def _watch_states(self) -> None:
        """Say once, in the log and on controller_status, that joint_states stopped: WARN, then ERROR."""
        if self.last_state_wall is None:
            return
        silent = time.monotonic() - self.last_state_wall
        level = 2 if silent > STATES_ERROR_S else 1 if silent > STATES_WARN_S else 0
        if level <= self.silence:
            return
        self.silence = level
        text = (f"no joint_states for {silent:.1f} s (the sim is paused, stopped or gone); "
                "waiting for them")
        if level == 2:
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)
        st = DiagnosticStatus(name="ehgo_controller: loop", hardware_id="qarm_ehgo", message=text,
                              level=DiagnosticStatus.ERROR if level == 2 else DiagnosticStatus.WARN)
        st.values = [KeyValue(key="states_silent_s", value=f"{silent:.3f}"),
                     KeyValue(key="samples", value=str(self.samples))]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def _check_pending(self) -> None:
        self._watch_states()
        self._ask_sim_clock()
        if self.pending is None:
            return
        stamp, y, since = self.pending
        if self.refs.empty:
            topic = self.resolve_topic_name("reference")
            self._say_once("first_reference", f"waiting for the first reference on {topic}")
            if self.sim_clock_mode == "lockstep":
                return  # lockstep time stands still until the loop is whole: nothing is lost by waiting
        limit = float(self.values["reference_wait_s"])
        if self.sim_clock_mode == "wall":  # time runs on: never wait as long as the sim's watchdog
            limit = min(limit, WALL_REFERENCE_WAIT_S)
        if time.monotonic() - since > limit:
            self.pending = None
            if self.sim_clock_mode is None:
                self.sim_clock_mode = "wall"  # no sim answered: do not wait on every sample
            if self.refs.empty:
                self.wait_disabled = True
                self.get_logger().warning("no reference arrived: holding the present pose until one does")
            self._compute(stamp, y)

    def _positions(self, msg: JointState) -> np.ndarray | None:
        if len(msg.position) != len(msg.name):
            self.problems("bad_length", f"joint_states: {len(msg.name)} names, {len(msg.position)} positions")
            return None
        index = {n: i for i, n in enumerate(msg.name)}
        missing = [j for j in ARM_JOINTS if j not in index]
        if missing:
            self.problems("missing_joint", f"joint_states lacks {missing}; holding the last command")
            return None
        y = np.array([msg.position[index[j]] for j in ARM_JOINTS], dtype=float)
        if not np.isfinite(y).all():
            self.problems("not_finite", f"joint_states position not finite: {y.tolist()}; holding")
            return None
        return y

    # -- control ---------------------------------------------------------------------------
    def _reference_for(self, stamp: int, y: np.ndarray) -> Reference:
        ref = self.refs.lookup(stamp)
        if ref is not None:
            if self.stale_reference:
                self.get_logger().info("the reference is back")
                self.stale_reference = False
            self.wait_disabled = False
            return ref
        if not self.refs.starts_after(stamp):
            if not self.stale_reference:
                self.stale_reference = True
                self.get_logger().warning("no reference covers this sample (the trajectory is silent): holding "
                                          "the last reference point, with zero velocity and acceleration")
            latest = self.refs.latest()
            assert latest is not None
            return latest
        self.samples_before_first_reference += 1
        self._say_once("holding", "no reference yet: holding the present pose (samples_before_first_reference)")
        if self.hold_ref is None:
            self.hold_ref = Reference.hold(y)
        return self.hold_ref

    def _compute(self, stamp: int, y: np.ndarray) -> None:
        ref = self._reference_for(stamp, y)
        if self.core is None:
            zeros = np.zeros(N_ARM)
            nan = np.full(N_ARM, np.nan)
            out = ControlStep(stamp, zeros, zeros, y - ref.position, nan, y.copy(), nan, nan, False)
            self._goal = ref.position
        else:
            out = self.core.step(stamp, y, ref)
        if out.restarted and self.last_out is not None and stamp < self.last_out.stamp_ns:
            self.get_logger().info("time went backwards (sim reset): observer restarted")
            self.hold_ref = Reference.hold(y)
        self.last_out = out
        self.samples += 1
        self._publish(stamp, out)
        slot = int(stamp * 1e-9 * float(self.values["diagnostics_rate_hz"]))
        if slot != self.last_diag_slot:
            self.last_diag_slot = slot
            self._publish_diagnostics(stamp, out)

    def _hold_output(self, stamp: int) -> None:
        if self.last_out is not None:
            self._publish(stamp, self.last_out)

    def _publish(self, stamp_ns: int, out: ControlStep) -> None:
        if self.mode == "position":
            self.pub_pos.publish(Float64MultiArray(data=[float(x) for x in self._goal]))
        else:
            cmd = self._cmd
            set_stamp(cmd.header.stamp, stamp_ns)
            cmd.effort = out.u.tolist()
            self.pub_cmd.publish(cmd)
        if self.pub_sigma is not None:
            self.sent_u[stamp_ns] = out.u.copy()
            if len(self.sent_u) > 8:
                del self.sent_u[min(self.sent_u)]
        obs = self._obs
        set_stamp(obs.header.stamp, stamp_ns)
        obs.position, obs.velocity, obs.effort = out.eta1.tolist(), out.eta2.tolist(), out.sigma.tolist()
        self.pub_obs.publish(obs)
        st = self._state
        set_stamp(st.header.stamp, stamp_ns)
        pt = st.points[0]
        pt.positions, pt.velocities = out.e1.tolist(), out.e2.tolist()
        pt.accelerations, pt.effort = out.u_raw.tolist(), out.u.tolist()
        self.pub_state.publish(st)

    def _publish_diagnostics(self, stamp_ns: int, out: ControlStep) -> None:
        """A status for people and tools watching the loop (run_experiment's progress line)."""
        arr = DiagnosticArray()
        set_stamp(arr.header.stamp, stamp_ns)
        st = DiagnosticStatus(name="ehgo_controller: loop", hardware_id="qarm_ehgo", level=DiagnosticStatus.OK)
        st.message = f"mode {self.mode}" + ("" if not self.refs.empty else "; waiting for the first reference")
        rejected = self.problems.counts.total()
        if rejected > self._status_counts:  # WARN while inputs are being rejected, not for ever after
            st.level, st.message = DiagnosticStatus.WARN, f"mode {self.mode}; rejected inputs, see values"
        if self.stale_reference:
            st.level = DiagnosticStatus.WARN
            st.message = f"mode {self.mode}; the trajectory is silent: holding the last reference point"
        self._status_counts = rejected
        values = {"samples": self.samples, "sim_time": f"{stamp_ns * 1e-9:.6f}",
                  "samples_before_first_reference": self.samples_before_first_reference,
                  "holding_last_reference": str(self.stale_reference).lower(),
                  "e1_max_abs_rad": f"{float(np.max(np.abs(out.e1[:3]))):.9f}",
                  **{f"rejected_{k}": v for k, v in self.problems.counts.items()}}
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.pub_diag.publish(arr)


def main(argv: list[str] | None = None) -> int:
    return run_node("ehgo_controller", SUMMARY, PARAMS, EhgoControllerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
