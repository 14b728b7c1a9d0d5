"""The run-data schema: a recorded run as arrays aligned on the sim's time base, by field meaning.

Messages are aligned on their header stamps (sim time): a sample is a stamp that has a
command, a ground truth and a reference. Every per-step topic of the wire interface that was
recorded is read back by its fields' meanings (`signals`); the columns the analysis uses
carry names of their own (COLUMNS). Used by bag_reader.load_run on a bag and by the test
harness on messages held in memory.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ehgo_control.recording.mcap_files import RunReadError
from qarm_ros import interface

Vec = NDArray[np.float64]

# RunData's columns: (topic, meaning) of the wire interface.
COLUMNS: dict[str, tuple[str, str]] = {
    "y": ("joint_states", "y"), "q": ("ground_truth", "q"), "qd": ("ground_truth", "qd"),
    "qdd_prev": ("ground_truth", "qdd_mean"), "r": ("reference", "r"), "r_dot": ("reference", "r_dot"),
    "r_ddot": ("reference", "r_ddot"), "e1": ("controller_state", "e1"), "e2": ("controller_state", "e2"),
    "u_raw": ("controller_state", "u_raw"), "u": ("controller_state", "u"), "eta1": ("observer_state", "eta1"),
    "eta2": ("observer_state", "eta2"), "sigma_hat": ("observer_state", "sigma_hat"),
}
NEEDED = ("ground_truth", "reference")  # with the command: controller_state, or a user's joint_effort_cmd
# A real arm's run has no ground truth: its samples are its states, its errors from the measured angles.
MEASURED = {"q": ("joint_states", "y"), "qd": ("joint_states", "speed")}
TRUTH, MEASURED_ONLY = "true", "measured"


@dataclass
class RunData:
    path: Path
    joints: list[str]
    t: Vec  # s, sim time of each control sample
    y: Vec  # measured angles
    q: Vec  # true angles
    qd: Vec
    qdd_prev: Vec  # mean true acceleration over the period ending at t
    r: Vec
    r_dot: Vec
    r_ddot: Vec
    e1: Vec
    e2: Vec
    u_raw: Vec
    u: Vec
    eta1: Vec
    eta2: Vec
    sigma_hat: Vec
    counts: dict[str, int]
    run_info: dict[str, str] = field(default_factory=dict)
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    diagnostics: dict[str, str] = field(default_factory=dict)
    recovered: bool = False
    missing: list[str] = field(default_factory=list)
    segments: int = 1  # runs of sim time; a reset (sim time going back) starts a new one; the last is kept
    unaligned: int = 0  # sim steps (ground truth) between the first and last sample lacking a command or reference
    unaligned_before: int = 0  # those before the first sample (the wall clock steps before the controller is up)
    parameter_changes: list[dict[str, Any]] = field(default_factory=list)  # runtime changes, with sim time
    signals: dict[str, dict[str, Vec]] = field(default_factory=dict)  # topic -> meaning -> (samples, joints)
    angles: str = TRUTH  # q and qd are the true state (a twin), or the measured angles and speeds (a real arm)
    last_state_s: float = 0.0  # the stamp of the last state recorded (answered or not)

    def param(self, node: str, name: str, default: Any) -> Any:
        """A recorded parameter of the node named `node` (in any namespace), else `default`."""
        for fqn, params in self.parameters.items():
            if fqn.endswith(f"/{node}") and name in params:
                return params[name]
        return default

    def arm_param(self, name: str, default: Any) -> Any:
        """A recorded parameter of the arm's node, the twin's or the real arm's (interface.ARM_NODES)."""
        missing = object()
        for node in interface.ARM_NODES:
            value = self.param(node, name, missing)
            if value is not missing:
                return value
        return default

    def node_parameters(self, node: str) -> dict[str, Any] | None:
        """Every recorded parameter of the node named `node` (in any namespace), or None."""
        return next((p for fqn, p in self.parameters.items() if fqn.endswith(f"/{node}")), None)

    @property
    def period_s(self) -> float:
        """The sim's control period T."""
        return 1.0 / float(self.arm_param("control_rate_hz", 500.0))


@dataclass
class RefPoint:
    """One point of a reference window, shaped like a one-point JointTrajectory."""

    joint_names: list[str]
    point: Any

    @property
    def points(self) -> list[Any]:
        return [self.point]


def aligned_topics() -> list[interface.Topic]:
    """The stamped per-step topics read back by meaning, and the reference (its windows as points)."""
    return [t for t in interface.TOPICS if t.fields and t.stamped and (t.per_step or t.layout == interface.WINDOW)]


def _as_read(spec: interface.Topic) -> interface.Topic:
    """How a held message of the topic is read: a reference point as the one point of a trajectory."""
    return replace(spec, layout=interface.POINT) if spec.layout == interface.WINDOW else spec


@dataclass
class TopicArrays:
    """One topic's messages as arrays: the last message of each stamp, stamps ascending (a reference's
    windows as their points, each at its own time)."""

    stamps: NDArray[np.int64]
    names: list[str]  # the joints its per-joint fields are in, in order
    fields: dict[str, Vec]  # message field -> (len(stamps), len(names)); NaN where the message's field was empty

    def at(self, field_name: str, joints: list[str], stamps: NDArray[np.int64]) -> Vec:
        """The field for `joints` at `stamps`; NaN where the topic has no message. KeyError for a joint it lacks."""
        index = {n: i for i, n in enumerate(self.names)}
        cols = [index[j] for j in joints]
        pos = np.searchsorted(self.stamps, stamps)
        found = pos < len(self.stamps)
        found[found] = self.stamps[pos[found]] == stamps[found]
        out = np.full((len(stamps), len(joints)), np.nan)
        out[found] = self.fields[field_name][pos[found]][:, cols]
        return out


def last_per_stamp(stamps: NDArray[np.int64]) -> NDArray[np.int64]:
    """Indices of the last message of each stamp (in the given order), ordered by stamp."""
    _uniq, first = np.unique(stamps[::-1], return_index=True)
    return np.asarray(len(stamps) - 1 - first, dtype=np.int64)


def _names(spec: interface.Topic, msg: Any) -> list[str]:
    return list(msg.joint_names if spec.layout in (interface.POINT, interface.WINDOW) else msg.name)


def arrays_of_messages(spec: interface.Topic, msgs: Mapping[int, Any]) -> TopicArrays:
    """Held messages by stamp (a reference's as RefPoints) as the topic's arrays, in the first one's joint order."""
    stamps = sorted(msgs)
    read = _as_read(spec)
    names = _names(read, msgs[stamps[0]])
    fields: dict[str, list[list[float]]] = {f: [] for f in spec.fields.values()}
    for s in stamps:
        msg = msgs[s]
        index = {n: i for i, n in enumerate(_names(read, msg))}
        order = [index[n] for n in names]
        target = msg.points[0] if read.layout == interface.POINT else msg
        for f in fields:
            values = getattr(target, f)
            fields[f].append([float(values[i]) for i in order] if len(values) else [math.nan] * len(order))
    return TopicArrays(np.asarray(stamps, dtype=np.int64), names,
                       {f: np.asarray(v, dtype=float).reshape(len(stamps), len(names)) for f, v in fields.items()})


def align_series(path: Path, series: Mapping[str, Mapping[int, Any]], counts: dict[str, int],
                 run_info: dict[str, str], params: dict[str, dict[str, Any]], diag: dict[str, str] | None = None,
                 recovered: bool = False, missing: list[str] | None = None) -> RunData:
    """Messages by topic name and stamp -> RunData (align_arrays on their arrays)."""
    specs = {t.name: t for t in aligned_topics()}
    topics = {name: arrays_of_messages(specs[name], msgs) for name, msgs in series.items() if name in specs and msgs}
    return align_arrays(path, topics, counts, run_info, params, diag, recovered, missing)


def align_arrays(path: Path, topics: Mapping[str, TopicArrays], counts: dict[str, int],
                 run_info: dict[str, str], params: dict[str, dict[str, Any]], diag: dict[str, str] | None = None,
                 recovered: bool = False, missing: list[str] | None = None) -> RunData:
    """Each aligned topic's arrays -> RunData, the samples every needed topic has.

    The command side is controller_state (the shipped controllers: e1, e2, Gamma and u) or,
    for a controller that publishes only joint_effort_cmd, its effort as u (Gamma = u, e1 and e2
    NaN). Any other aligned topic missing at a sample gives NaN there.
    """
    command = "controller_state" if "controller_state" in topics else "joint_effort_cmd"
    if command not in topics:
        raise RunReadError(f"{path}: neither controller_state nor joint_effort_cmd was recorded")
    truth = "ground_truth" if "ground_truth" in topics else "joint_states"
    if truth not in topics:
        raise RunReadError(f"{path}: neither ground_truth nor joint_states was recorded")
    if "reference" not in topics:
        raise RunReadError(f"{path}: no sample has a command, {truth} and reference together")
    stamps = np.intersect1d(np.intersect1d(topics[command].stamps, topics[truth].stamps), topics["reference"].stamps)
    if not len(stamps):
        raise RunReadError(f"{path}: no sample has a command, {truth} and reference together")
    joints = [n for n in topics[truth].names if n != interface.GRIPPER_JOINT]
    signals: dict[str, dict[str, Vec]] = {}
    for spec in aligned_topics():
        if spec.name in topics:
            signals[spec.name] = {m: topics[spec.name].at(f, joints, stamps) for m, f in spec.fields.items()}
    if command == "joint_effort_cmd":  # a user's controller: its commands are all it tells
        u = signals["joint_effort_cmd"]["u"]
        signals["controller_state"] = {"e1": np.full_like(u, np.nan), "e2": np.full_like(u, np.nan),
                                       "u_raw": u, "u": u}
    empty = np.full((len(stamps), len(joints)), np.nan)
    columns = COLUMNS if truth == "ground_truth" else {**COLUMNS, **MEASURED}
    arrays = {col: signals.get(topic, {}).get(meaning, empty) for col, (topic, meaning) in columns.items()}
    t = np.asarray((stamps - stamps[0]) * 1e-9 + stamps[0] * 1e-9, dtype=np.float64)
    every = topics[truth].stamps
    lacking = every[(every <= stamps[-1]) & ~np.isin(every, stamps)]
    before = int((lacking < stamps[0]).sum())
    return RunData(path=path, joints=joints, t=t, counts=counts, run_info=run_info, parameters=params,
                   diagnostics=diag or {}, recovered=recovered, missing=missing or [],
                   unaligned=len(lacking) - before, unaligned_before=before, signals=signals,
                   last_state_s=float(every[-1] * 1e-9),
                   angles=TRUTH if truth == "ground_truth" else MEASURED_ONLY, **cast("dict[str, Any]", arrays))
