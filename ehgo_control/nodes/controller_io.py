"""What the controller node reads, says and sends, apart from the maths: input checks by the wire
interface's field meanings, its answers to each state, the watch on joint_states going silent,
and controller_status."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ehgo_control.control.reference_buffer import Window, window_from_msg
from ehgo_control.control.types import ControlStep
from qarm_ros import interface
from qarm_ros.interface import ARM_JOINTS, CONTROLLER_STATUS
from qarm_ros.stamps import set_stamp
from qarm_ros.topics import publisher

STATES_WARN_S, STATES_ERROR_S = 1.0, 5.0  # wall seconds without joint_states before WARN, ERROR
HARDWARE_ID = "qarm_ehgo"


class Answers:
    """What the controller publishes for each state, stamped with it: the command (u, or in position mode
    the goal), observer_state (eqs. 16-18) and controller_state (e1, e2, Gamma of eq. 11, u after eq. 19)."""

    def __init__(self, node: Any, position: bool) -> None:
        self.position = position
        self.cmd_pub = publisher(node, "joint_position_cmd" if position else "joint_effort_cmd")
        self.obs_pub = publisher(node, "observer_state")
        self.state_pub = publisher(node, "controller_state")
        self.spec = {name: interface.topic(name) for name in ("joint_effort_cmd", "observer_state", "controller_state")}
        # Reused for every publish (publish() serializes at once); only values change.
        self._cmd = JointState(name=list(ARM_JOINTS))
        self._obs = JointState(name=list(ARM_JOINTS))
        self._state = JointTrajectory(joint_names=list(ARM_JOINTS), points=[JointTrajectoryPoint()])

    def publish(self, stamp_ns: int, out: ControlStep, goal: np.ndarray | None) -> None:
        if self.position:
            assert goal is not None
            self.cmd_pub.publish(Float64MultiArray(data=[float(x) for x in goal]))
        else:
            set_stamp(self._cmd.header.stamp, stamp_ns)
            interface.encode(self.spec["joint_effort_cmd"], self._cmd, {"u": out.u.tolist()})
            self.cmd_pub.publish(self._cmd)
        set_stamp(self._obs.header.stamp, stamp_ns)
        interface.encode(self.spec["observer_state"], self._obs,
                         {"eta1": out.eta1.tolist(), "eta2": out.eta2.tolist(), "sigma_hat": out.sigma.tolist()})
        self.obs_pub.publish(self._obs)
        set_stamp(self._state.header.stamp, stamp_ns)
        interface.encode(self.spec["controller_state"], self._state,
                         {"e1": out.e1.tolist(), "e2": out.e2.tolist(), "u_raw": out.u_raw.tolist(),
                          "u": out.u.tolist()})
        self.state_pub.publish(self._state)


class InputRejected(ValueError):
    """An input that is not used: `kind` names its counter, the message says why."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def measured_angles(msg: Any) -> np.ndarray:
    """The encoder angles y of a joint_states message, by Quanser's joint names."""
    field = interface.topic("joint_states").fields["y"]
    values = getattr(msg, field)
    if len(values) != len(msg.name):
        raise InputRejected("bad_length", f"joint_states: {len(msg.name)} names, {len(values)} positions")
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [j for j in ARM_JOINTS if j not in index]
    if missing:
        raise InputRejected("missing_joint", f"joint_states lacks {missing}; holding the last command")
    y = np.array([values[index[j]] for j in ARM_JOINTS], dtype=float)
    if not np.isfinite(y).all():
        raise InputRejected("not_finite", f"joint_states position not finite: {y.tolist()}; holding")
    return y


def measured_speeds(msg: Any) -> np.ndarray:
    """The servos' speed readings of a joint_states message, by joint name: NaN for each joint where the
    message has none (an empty or short velocity field) or a non-finite one (controllers that use the
    reading then do without it for that sample). Call after measured_angles accepted the message."""
    values = getattr(msg, interface.topic("joint_states").fields["speed"])
    if len(values) != len(msg.name):
        return np.full(len(ARM_JOINTS), np.nan)
    index = {n: i for i, n in enumerate(msg.name)}
    v = np.array([values[index[j]] for j in ARM_JOINTS], dtype=float)
    return np.where(np.isfinite(v), v, np.nan)


def reference_window(msg: Any) -> Window:
    """A reference message as a Window in joint order, checked."""
    try:
        order = [list(msg.joint_names).index(j) for j in ARM_JOINTS]
    except ValueError:
        raise InputRejected("bad_reference", f"reference lacks a joint of {ARM_JOINTS}: "
                                             f"{list(msg.joint_names)}") from None
    if not msg.points or any(len(p.positions) != len(msg.joint_names) for p in msg.points):
        raise InputRejected("bad_reference", "reference has no points or wrong-length positions")
    window = window_from_msg(msg, order)
    if not (np.isfinite(window.position).all() and np.isfinite(window.velocity).all()
            and np.isfinite(window.acceleration).all()):
        raise InputRejected("bad_reference", "reference holds a non-finite value")
    return window


def true_state(msg: Any) -> dict[str, np.ndarray]:
    """A ground_truth message by meaning (q, qd, qdd_mean, torque), in joint order."""
    try:
        values = interface.decode(interface.topic("ground_truth"), msg, ARM_JOINTS)
    except (KeyError, IndexError):
        raise InputRejected("bad_ground_truth", "ground_truth lacks an arm joint") from None
    return {k: np.asarray(v, dtype=float) for k, v in values.items()}


@dataclass
class StatesWatch:
    """joint_states going silent: WARN after STATES_WARN_S, ERROR after STATES_ERROR_S, said once each."""

    last_seen: float | None = None  # when the last joint_states sample came (monotonic)
    level: int = 0  # 0 arriving, 1 WARN, 2 ERROR

    def seen(self, now: float) -> str | None:
        """A sample came; what to say if it ends a silence."""
        back = None
        if self.level and self.last_seen is not None:
            back = f"joint_states are back after {now - self.last_seen:.1f} s"
            self.level = 0
        self.last_seen = now
        return back

    def check(self, now: float) -> tuple[int, float] | None:
        """(new level, silent seconds) when the silence reaches a higher level, else None."""
        if self.last_seen is None:
            return None
        silent = now - self.last_seen
        level = 2 if silent > STATES_ERROR_S else 1 if silent > STATES_WARN_S else 0
        if level <= self.level:
            return None
        self.level = level
        return level, silent


def silence_status(level: int, silent: float, samples: int) -> tuple[DiagnosticArray, str]:
    """controller_status saying that joint_states stopped, and the text for the log."""
    text = f"no joint_states for {silent:.1f} s (the sim is paused, stopped or gone); waiting for them"
    st = DiagnosticStatus(name=CONTROLLER_STATUS, hardware_id=HARDWARE_ID, message=text,
                          level=DiagnosticStatus.ERROR if level == 2 else DiagnosticStatus.WARN)
    st.values = [KeyValue(key="states_silent_s", value=f"{silent:.3f}"), KeyValue(key="samples", value=str(samples))]
    return DiagnosticArray(status=[st]), text


def loop_status(mode: str, out: ControlStep, samples: int, waiting_first: bool, stale: bool, before_first: int,
                rejected: dict[str, int], rejecting: bool, bridged: int = 0,
                tone_hz: Sequence[float | None] = ()) -> DiagnosticArray:
    """controller_status of one sample: for people and tools watching the loop (run_experiment's progress);
    tone_hz: the disturbance frequency of each joint's internal-model filter, where it has one."""
    st = DiagnosticStatus(name=CONTROLLER_STATUS, hardware_id=HARDWARE_ID, level=DiagnosticStatus.OK)
    st.message = f"mode {mode}" + ("; waiting for the first reference" if waiting_first else "")
    if rejecting:  # WARN while inputs are being rejected, not for ever after
        st.level, st.message = DiagnosticStatus.WARN, f"mode {mode}; rejected inputs, see values"
    if stale:
        st.level = DiagnosticStatus.WARN
        st.message = f"mode {mode}; the trajectory is silent: holding the last reference point"
    values = {"samples": samples, "sim_time": f"{out.stamp_ns * 1e-9:.6f}",
              "samples_before_first_reference": before_first, "holding_last_reference": str(stale).lower(),
              "bridged_states": bridged,
              "e1_max_abs_rad": f"{float(np.max(np.abs(out.e1[:3]))):.9f}",
              **{f"tone_hz_{j}": f"{f:.3f}" for j, f in zip(ARM_JOINTS[:len(tone_hz)], tone_hz, strict=True)
                 if f is not None},
              **{f"rejected_{k}": v for k, v in rejected.items()}}
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.status = [st]
    return arr
