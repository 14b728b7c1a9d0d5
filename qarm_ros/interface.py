"""The wire interface: every topic of an arm's namespace, its type, QoS and meaning, in one table.

Every list of topics in the package derives from TOPICS: what the arm's node publishes and
counts, what the recorder subscribes to at once, what the runner waits to see matched and
recorded, the recorder's progress protocol, and how a message's fields are read back by
meaning (`encode`, `decode`). Adding a row is the only change a new topic needs.

No rclpy here (types are named, not imported): the ROS-free cores import this module too.
Joint names are Quanser's (its ROS 2 driver `qarm_hardware`), part of the interface.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

ARM_JOINTS: tuple[str, ...] = ("base_joint", "shoulder_joint", "arm_joint", "wrist_joint")
GRIPPER_JOINT = "gripper_joint"
WITH_GRIPPER: tuple[str, ...] = (*ARM_JOINTS, GRIPPER_JOINT)

# Who publishes a topic (a node name), or `any` for the commands a user's program may send.
ARM, CONTROLLER, TRAJECTORY, RECORDER, ANY = "qarm_sim", "ehgo_controller", "trajectory", "recorder", "any"
# The arm's node is the twin's (qarm_sim) or the real arm's over its HIL board (qarm_hil): one interface.
HIL_ARM = "qarm_hil"
ARM_NODES = (ARM, HIL_ARM)

# Field layouts: where a meaning sits in a message of that layout.
JOINT_STATE = "joint_state"  # sensor_msgs/JointState: name, position, velocity, effort
POINT = "point"  # trajectory_msgs/JointTrajectory with one point: positions, velocities, accelerations, effort
WINDOW = "window"  # trajectory_msgs/JointTrajectory, every point at stamp + time_from_start
CLOCK = "clock"  # rosgraph_msgs/Clock: the message is the stamp
OTHER = "other"  # no per-joint fields read by meaning


@dataclass(frozen=True)
class Topic:
    """One row of the wire interface.

    name: relative to the namespace (default /qarm), or absolute (/clock).
    qos: the publisher's profile (qarm_ros.qos.profile): loop, answer, latched or status.
    per_step: one message per control period (what lockstep backpressure counts, for the arm's).
    recorded: the recorder subscribes to it from the start (others it finds, or skips: `skip`).
    stamped: header.stamp is the sim time of the state it belongs to.
    readers: the nodes of the loop that read it (what the runner waits to see matched).
    fields: meaning -> message field, read and written by `encode` / `decode`.
    twin_only: published by the twin, not by a real arm (ground truth).
    republished: sent again with a lockstep state nobody answered.
    every_state: a per-step topic with a message for every state, the first included (sigma_true
    starts at the second: it needs the command of the state before).
    stream: one of the loop's streams though not per step (the reference windows); per-step topics
    are streams too (`streamed`): the ones the loop_qos choice applies to (qarm_ros.qos).
    """

    name: str
    type: str
    publisher: str
    meaning: str
    qos: str = "loop"
    per_step: bool = False
    recorded: bool = True
    stamped: bool = False
    readers: tuple[str, ...] = ()
    layout: str = OTHER
    fields: Mapping[str, str] = field(default_factory=dict)
    joints: tuple[str, ...] = ARM_JOINTS
    twin_only: bool = False
    republished: bool = False
    skip: bool = False
    every_state: bool = True
    stream: bool = False

    @property
    def streamed(self) -> bool:
        return self.per_step or self.stream


TOPICS: tuple[Topic, ...] = (
    Topic("joint_states", "sensor_msgs/msg/JointState", ARM, "encoder angle (rad), Dynamixel speed (rad/s), motor "
          "current (A), Quanser's names with the gripper", per_step=True, stamped=True,
          readers=(CONTROLLER, TRAJECTORY, RECORDER), layout=JOINT_STATE, joints=WITH_GRIPPER,
          fields={"y": "position", "speed": "velocity", "current": "effort"}, republished=True),
    Topic("/clock", "rosgraph_msgs/msg/Clock", ARM, "sim time", per_step=True, layout=CLOCK, republished=True),
    Topic("ground_truth", "trajectory_msgs/msg/JointTrajectory", ARM, "true q, qd; mean qdd and mean motor torque "
          "of the period ending at the stamp", per_step=True, stamped=True, readers=(RECORDER,), layout=POINT,
          fields={"q": "positions", "qd": "velocities", "qdd_mean": "accelerations", "torque": "effort"},
          twin_only=True),
    Topic("pwm_duty", "sensor_msgs/msg/JointState", ARM, "duty v_k = xi_k (u_k + delta_k) applied over the period "
          "ending at the stamp, after clipping", per_step=True, stamped=True, layout=JOINT_STATE,
          fields={"duty": "effort"}),
    Topic("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", ARM, "per joint duty, current, torque; the "
          "interface's counters", stamped=True, readers=(RECORDER,)),
    Topic("robot_markers", "visualization_msgs/msg/MarkerArray", ARM, "the arm, tool, reference and trace"),
    Topic("robot_description", "std_msgs/msg/String", ARM, "the URDF", qos="latched"),
    Topic("arm_info", "std_msgs/msg/String", ARM, "JSON: the backend, clock_mode, control_rate_hz", qos="latched"),
    Topic("joint_effort_cmd", "sensor_msgs/msg/JointState", CONTROLLER, "PWM mode: effort = u_k by joint name; "
          "the stamp of the state it answers", qos="answer", per_step=True, stamped=True, readers=(ARM, RECORDER),
          layout=JOINT_STATE, fields={"u": "effort"}),
    Topic("joint_position_cmd", "std_msgs/msg/Float64MultiArray", CONTROLLER, "position mode: 4 angles (rad)",
          qos="answer"),
    Topic("gripper_cmd", "std_msgs/msg/Float64", ANY, "0 (open) .. 1 (closed)"),
    Topic("led_cmd", "std_msgs/msg/Float64MultiArray", ANY, "RGB 0..1"),
    Topic("disturbance_cmd", "sensor_msgs/msg/JointState", ANY, "per named joint: amplitude, frequency (Hz), "
          "phase (rad) of delta_k", layout=JOINT_STATE,
          fields={"amplitude": "position", "frequency": "velocity", "phase": "effort"}),
    Topic("observer_state", "sensor_msgs/msg/JointState", CONTROLLER, "eta1_hat, eta2_hat, sigma_hat (eqs. 16-18)",
          qos="answer", per_step=True, stamped=True, layout=JOINT_STATE,
          fields={"eta1": "position", "eta2": "velocity", "sigma_hat": "effort"}),
    Topic("controller_state", "trajectory_msgs/msg/JointTrajectory", CONTROLLER, "e1, e2, Gamma of eq. 11 before "
          "saturation, u sent (eq. 19)", qos="answer", per_step=True, stamped=True, layout=POINT,
          fields={"e1": "positions", "e2": "velocities", "u_raw": "accelerations", "u": "effort"}),
    Topic("sigma_true", "sensor_msgs/msg/JointState", CONTROLLER, "the true sigma (eq. 3), on the twin only",
          qos="answer", per_step=True, stamped=True, layout=JOINT_STATE, fields={"sigma": "effort"}, twin_only=True,
          every_state=False),
    Topic("controller_status", "diagnostic_msgs/msg/DiagnosticArray", CONTROLLER, "mode, samples, max abs(e1), "
          "rejected inputs", stamped=True),
    Topic("reference", "trajectory_msgs/msg/JointTrajectory", TRAJECTORY, "windows of r1, r1_dot, r1_ddot",
          qos="answer", stamped=True, stream=True, readers=(CONTROLLER,), layout=WINDOW,
          fields={"r": "positions", "r_dot": "velocities", "r_ddot": "accelerations"}),
    Topic("recorder_status", "diagnostic_msgs/msg/DiagnosticArray", RECORDER, "bag path, messages per topic",
          qos="status", recorded=False, skip=True),
    Topic("recorder_progress", "std_msgs/msg/UInt64MultiArray", RECORDER, "messages of the arm's per-step topics "
          "taken (lockstep backpressure)", qos="status"),
    Topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent", ANY, "parameter changes", qos="status"),
    Topic("/rosout", "rcl_interfaces/msg/Log", ANY, "log lines", qos="status"),
)

# The loop's streams (Topic.streamed) are RELIABLE as the table says, or, by every loop node's
# loop_qos parameter, ROS 2's sensor-data profile (BEST_EFFORT, KEEP_LAST 5; qarm_ros.qos): a sample
# lost on a link is gone and holds back none after it. Lockstep needs every state answered: reliable.
LOOP_QOS = ("reliable", "sensor_data")
LOOP_QOS_PARAM = ("reliable", "QoS of the loop's streams (per-step topics and reference): reliable (lossless; "
                              "lockstep needs it) or sensor_data (BEST_EFFORT, KEEP_LAST 5, for a wall-clock "
                              "loop over a lossy link); the same on every node of the loop")


def loop_qos_problem(value: Any) -> str | None:
    """Why `value` is no loop_qos, or None."""
    return None if value in LOOP_QOS else f"loop_qos must be one of {LOOP_QOS}, got {value!r}"


# Status names in diagnostics and controller_status.
SIM_STATUS = "qarm_sim: interface"
CONTROLLER_STATUS = "ehgo_controller: loop"
RECORDER_STATUS = "recorder"


def joint_status(joint: str) -> str:
    return f"qarm_sim: {joint}"


# The arm's services (std_srvs): reset (to reset_pose, time 0), pause (SetBool), step (step_count periods),
# the twin's only (a real arm refuses them, saying why); estop (every PWM 0, latched) and rearm, both arms'.
SERVICES = {"reset": "std_srvs/srv/Trigger", "pause": "std_srvs/srv/SetBool", "step": "std_srvs/srv/Trigger",
            "estop": "std_srvs/srv/Trigger", "rearm": "std_srvs/srv/Trigger"}

# The recorder's progress protocol (lockstep backpressure): the recorder publishes, on PROGRESS_TOPIC,
# how many of each of progress_topics() it has taken, every PROGRESS_EVERY messages; the arm holds
# while more than BACKLOG are untaken, fewer than its publishers' history (qarm_ros.qos.LOOP_DEPTH).
PROGRESS_TOPIC = "recorder_progress"
PROGRESS_EVERY = 25
BACKLOG = 75
# The recorder's counts on recorder_status: the topic's full name, and "stamp:" + it for the newest stamp.
STAMP_KEY = "stamp:"
MATCHED_KEY = "matched:"
STAMPS_KEY = "stamps:"  # + the topic's full name: how many distinct stamps of it the recorder holds
STOPPED_KEY = "stopped"  # why the recorder stopped recording (a full disk), once it has


def topic(name: str) -> Topic:
    for t in TOPICS:
        if t.name == name:
            return t
    raise KeyError(f"{name!r} is not in the wire interface")


def published_by(node: str) -> list[Topic]:
    return [t for t in TOPICS if t.publisher == node]


def recorded() -> list[Topic]:
    return [t for t in TOPICS if t.recorded]


def progress_topics() -> tuple[str, ...]:
    """The arm's per-step recorded topics, in table order: the slots of recorder_progress."""
    return tuple(t.name for t in TOPICS if t.publisher == ARM and t.per_step and t.recorded)


def skipped() -> set[str]:
    return {t.name for t in TOPICS if t.skip}


def latched() -> set[str]:
    return {t.name for t in TOPICS if t.qos == "latched"}


def full_name(name: str, namespace: str) -> str:
    """A table name under `namespace` (/qarm): relative ones get it, absolute ones (/clock) keep theirs."""
    return name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"


def short_name(full: str) -> str:
    """The table's name for a recorded topic's full name: /qarm/joint_states -> joint_states, /clock stays."""
    if any(t.name == full for t in TOPICS if t.name.startswith("/")):
        return full
    return full.rsplit("/", 1)[-1]


# -- fields by meaning ------------------------------------------------------------------------------


def _target(spec: Topic, msg: Any) -> Any:
    return msg.points[0] if spec.layout == POINT else msg


def encode(spec: Topic, msg: Any, values: Mapping[str, Sequence[float]]) -> None:
    """Write `values` (meaning -> one value per joint of spec.joints, in that order) into msg's fields.

    For a POINT topic msg has its one point already; for a WINDOW topic msg is one of its points.
    Meanings absent from `values` are left as they are.
    """
    target = _target(spec, msg)
    for meaning, name in spec.fields.items():
        if meaning in values:
            setattr(target, name, values[meaning])


def decode(spec: Topic, msg: Any, joints: Sequence[str] | None = None) -> dict[str, list[float]]:
    """The message's fields by meaning, each as floats in the order of `joints` (default spec.joints,
    those the message names); an empty field reads NaN. Raises KeyError when the message lacks a
    joint, IndexError when a field is shorter than its names."""
    names = list(msg.joint_names if spec.layout in (POINT, WINDOW) else msg.name)
    index = {n: i for i, n in enumerate(names)}
    order = [index[j] for j in (joints or [j for j in spec.joints if j in index])]
    target = _target(spec, msg)
    out = {}
    for meaning, name in spec.fields.items():
        values = getattr(target, name)
        out[meaning] = [float(values[i]) for i in order] if len(values) else [math.nan] * len(order)
    return out


def window_points(msg: Any) -> Iterable[tuple[int, Any]]:
    """A WINDOW message's points with the sim time (ns) each stands for."""
    base = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    for pt in msg.points:
        yield base + int(pt.time_from_start.sec) * 1_000_000_000 + int(pt.time_from_start.nanosec), pt
