"""Read a recorded run into aligned numpy arrays.

Messages are aligned on their header stamps (sim time), read by the wire interface's field
meanings (run_data). Two ways to the same arrays: fixed-offset views of the payloads
(fast_read: no message deserialised), and, where a bag has no fixed layout, every message
deserialised with rosbags (independent of the writer; the tests hold the two equal). A bag left
without its summary by a SIGKILL is first recovered: its complete records are streamed into a
new, indexed bag under `<run>/recovered/`, which is then read. A sim reset (sim time going back)
starts a new segment; the last one is kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ehgo_control.recording.cdr_views import Bag, channel_messages
from ehgo_control.recording.fast_read import STORE, NoFastPath, few_messages, read_topics, sim_time_order
from ehgo_control.recording.mcap_files import RunReadError, read_metadata, readable_bag
from ehgo_control.recording.run_data import (
    COLUMNS,
    NEEDED,
    RefPoint,
    RunData,
    align_arrays,
    align_series,
    aligned_topics,
)
from qarm_ros.interface import SIM_STATUS, window_points
from qarm_ros.stamps import stamp_to_ns

IN_FLIGHT_NS = 500_000_000  # after a reset, a message stamped this far past the newest state is from before it


def load_run(path: Path | str) -> RunData:
    """Read `path` (a run folder or an .mcap file) into arrays aligned on sim time."""
    files, recovered = readable_bag(Path(path))
    if not recovered:
        try:
            return load_fast(Path(path), files)
        except NoFastPath:
            pass
    return load_messages(Path(path), files, recovered)


def _needed(where: Path, present: set[str], used: set[str]) -> list[str]:
    """The topics the analysis uses that the bag lacks; RunReadError when one it needs is among them."""
    measured_only = "ground_truth" not in present and "joint_states" in present  # a real arm's run
    missing = sorted(t for t in used if t not in present and not (measured_only and t == "ground_truth"))
    needed = {*NEEDED, "joint_effort_cmd" if "joint_effort_cmd" in used else "controller_state"}
    if measured_only:
        needed = needed - {"ground_truth"} | {"joint_states"}
    if needed & set(missing):
        raise RunReadError(f"{where}: missing topic(s) {sorted(needed & set(missing))} needed for analysis")
    return missing


def _sim_status(msg: Any) -> dict[str, str] | None:
    for st in msg.status:
        if st.name == SIM_STATUS:
            return {kv.key: kv.value for kv in st.values}
    return None


def load_fast(path: Path, files: list[Path]) -> RunData:
    """load_run through fixed-offset views (fast_read); NoFastPath where the bag has no fixed layout."""
    run_info, params = read_metadata(files)
    try:
        bag = Bag(files, cached=True)
    except RunReadError as exc:
        raise NoFastPath(str(exc)) from None
    topics, counts = read_topics(bag)
    used = {topic for topic, _m in COLUMNS.values()}
    if "controller_state" not in topics:
        used.add("joint_effort_cmd")
    missing = _needed(files[0], set(topics), used)
    gt = [t for t in counts if t.rsplit("/", 1)[-1] == "ground_truth" and counts[t]]
    gt_log = gt_stamp = np.zeros(0, dtype=np.int64)
    if gt:
        gt_log, gt_stamp = sim_time_order(bag, gt[0])
        if np.any(np.diff(gt_stamp) < 0):
            raise NoFastPath("the sim was reset: segments")
    diag: dict[str, str] = {}
    changes: list[dict[str, Any]] = []
    for full in counts:
        name = full.rsplit("/", 1)[-1]
        if name == "diagnostics" and counts[full]:
            for _log, data in reversed(channel_messages(bag, full)):  # the newest with the sim's counts
                found = _sim_status(STORE.deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray"))
                if found is not None:
                    diag = found
                    break
        elif name == "parameter_events" and counts[full]:
            for log, msg in few_messages(bag, full, "rcl_interfaces/msg/ParameterEvent"):
                k = int(np.searchsorted(gt_log, log, side="right")) - 1
                newest = int(gt_stamp[k]) if k >= 0 else 0
                changes += [{**c, "sim_time": max(newest, 0) * 1e-9, "segment": 1} for c in parameter_changes(msg)]
    run = align_arrays(path, topics, counts, run_info, params, diag, False, missing)
    run.segments, run.parameter_changes = 1, changes
    return run


def load_messages(path: Path, files: list[Path], recovered: bool) -> RunData:
    """load_run message by message, with rosbags: any bag, resets and recovered copies included."""
    from rosbags.highlevel import AnyReader  # the rosbag2 reader: only off the fast path

    run_info, params = read_metadata(files)
    file = files[0]
    series: dict[str, dict[int, Any]] = {}
    wanted = {t.name for t in aligned_topics()}
    used = {topic for topic, _m in COLUMNS.values()}
    counts: dict[str, int] = {}
    diag: dict[str, str] = {}
    segments, newest = 1, -1  # the sim's newest ground_truth stamp in the present segment
    changes: list[dict[str, Any]] = []
    try:
        with AnyReader([file.parent], default_typestore=STORE) as reader:
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            names = {c.topic.rsplit("/", 1)[-1] for c in reader.connections if c.msgcount}
            if "controller_state" not in names:  # a controller of the user's: its commands are what it tells
                used.add("joint_effort_cmd")
            read = wanted | {"diagnostics", "parameter_events"}
            cons = [c for c in reader.connections if c.topic.rsplit("/", 1)[-1] in read]
            for con, _t, raw in reader.messages(connections=cons):
                name = con.topic.rsplit("/", 1)[-1]
                msg: Any = reader.deserialize(raw, con.msgtype)
                if name == "diagnostics":
                    diag = _sim_status(msg) or diag
                    continue
                if name == "parameter_events":  # timed by the sim's newest state when it was recorded
                    changes += [{**c, "sim_time": max(newest, 0) * 1e-9, "segment": segments}
                                for c in parameter_changes(msg)]
                    continue
                stamp = stamp_to_ns(msg.header.stamp)
                if name == "ground_truth":
                    if stamp < newest:  # the sim was reset: keep only what follows
                        segments += 1
                        series = {}
                    newest = stamp
                elif segments > 1 and stamp > newest + IN_FLIGHT_NS:
                    continue  # from before the reset, still in flight when it happened
                if name == "reference":  # a window: every point is the reference at its own time
                    refs = series.setdefault(name, {})
                    for at, pt in window_points(msg):
                        refs[at] = RefPoint(list(msg.joint_names), pt)
                    continue
                series.setdefault(name, {})[stamp] = msg
    except RunReadError:
        raise
    except Exception as exc:
        raise RunReadError(f"{file}: cannot read the bag ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    missing = _needed(file, set(series), used)
    run = align_series(path, series, counts, run_info, params, diag, recovered, missing)
    run.segments, run.parameter_changes = segments, changes
    return run


PARAMETER_FIELDS = ("bool_value", "integer_value", "double_value", "string_value", "byte_array_value",
                    "bool_array_value", "integer_array_value", "double_array_value", "string_array_value")


def parameter_changes(msg: Any) -> list[dict[str, Any]]:
    """A /parameter_events message as changes {node, name, value} (start-up declarations left out)."""
    out = []
    for p in msg.changed_parameters:
        kind = p.value.type  # rcl_interfaces/ParameterType: 1..9 as PARAMETER_FIELDS, 0 not set
        value: Any = getattr(p.value, PARAMETER_FIELDS[kind - 1]) if 1 <= kind <= len(PARAMETER_FIELDS) else None
        out.append({"node": msg.node, "name": p.name, "value": value.tolist() if hasattr(value, "tolist") else value})
    return out
