"""load_run's fast path: every aligned topic read through fixed-offset views of its CDR payloads.

A topic whose messages all have one size and one layout (the same names, sequence lengths and
padding: every byte but the stamp's and the doubles' the same as the first message's) is read
as numpy views at the offsets the first message's layout gives (cdr_views.channel_records):
no message is deserialised. Diagnostics (the sim's last counts) and parameter events are few
and deserialised with rosbags. Anything else (sizes that differ, a reset, an unfinished bag)
raises NoFastPath, and bag_reader reads the run message by message, with the same result.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from ehgo_control.recording.cdr_views import Bag, _cdr_align, _u32, channel_messages, channel_records
from ehgo_control.recording.mcap_files import RunReadError
from ehgo_control.recording.run_data import TopicArrays, aligned_topics, last_per_stamp
from qarm_ros import interface

JOINT_STATE_FIELDS = ("position", "velocity", "effort")
POINT_FIELDS = ("positions", "velocities", "accelerations", "effort")
STORE = get_typestore(Stores.ROS2_JAZZY)


class NoFastPath(Exception):
    """This topic or bag has no fixed layout: read it message by message."""


@dataclass
class Layout:
    names: list[str]
    arrays: dict[tuple[int, str], tuple[int, int]]  # (point, field) -> (offset, count); point -1: the message's
    tfs: list[int]  # per point: the offset of its time_from_start
    data: NDArray[np.bool_]  # the bytes that may differ between messages (the stamp, the doubles)


def _string(payload: bytes, off: int) -> tuple[str, int]:
    off = _cdr_align(off, 4)
    n = _u32(payload, off)
    return payload[off + 4:off + 4 + n - 1].decode(), off + 4 + n


def _doubles(payload: bytes, off: int) -> tuple[int, int, int]:
    """(offset of the data, count, end) of a sequence<double> at `off`."""
    off = _cdr_align(off, 4)
    count = _u32(payload, off)
    data = _cdr_align(off + 4, 8) if count else off + 4
    return data, count, data + 8 * count


def layout(payload: bytes, kind: str) -> Layout:
    """The layout of one CDR message: JointState (joint_state) or JointTrajectory (point, window)."""
    _frame, off = _string(payload, 12)  # after the encapsulation header (4) and the stamp (8)
    off = _cdr_align(off, 4)
    names = []
    count = _u32(payload, off)
    off += 4
    for _ in range(count):
        name, off = _string(payload, off)
        names.append(name)
    data = np.zeros(len(payload), dtype=bool)
    data[4:12] = True
    arrays: dict[tuple[int, str], tuple[int, int]] = {}
    tfs: list[int] = []

    def take(point: int, name: str, at: int) -> int:
        start, n, end = _doubles(payload, at)
        arrays[point, name] = (start, n)
        data[start:end] = True
        return end

    if kind == interface.JOINT_STATE:
        for name in JOINT_STATE_FIELDS:
            off = take(-1, name, off)
    else:
        off = _cdr_align(off, 4)
        points = _u32(payload, off)
        off += 4
        for p in range(points):
            for name in POINT_FIELDS:
                off = take(p, name, off)
            off = _cdr_align(off, 4)
            tfs.append(off)
            off += 8
    if off != len(payload):
        raise NoFastPath(f"layout ends at {off}, the message at {len(payload)}")
    return Layout(names, arrays, tfs, data)


def _view(raw: NDArray[np.uint8], off: int, n: int, dtype: str) -> NDArray[Any]:
    size = np.dtype(dtype).itemsize
    return np.ascontiguousarray(raw[:, off:off + size * n]).view(dtype)


def topic_arrays(file: Path | Bag, full_topic: str, spec: interface.Topic) -> TopicArrays | None:
    """The topic's arrays through fixed-offset views; None when it has no message; NoFastPath when it
    has no fixed layout."""
    try:
        raw, _log = channel_records(file, full_topic)
    except Exception as exc:  # sizes differ, a compression without a fast path
        raise NoFastPath(str(exc)) from None
    if raw.size == 0:
        return None
    kind = interface.JOINT_STATE if spec.layout == interface.JOINT_STATE else interface.POINT
    lay = layout(raw[0].tobytes(), kind)
    fixed = ~lay.data
    if not (raw[:, fixed] == raw[0, fixed]).all():
        raise NoFastPath(f"{full_topic}: the messages' layouts differ")
    stamp = _view(raw, 4, 2, "<u4")
    stamps = stamp[:, 0].astype(np.int64) * 1_000_000_000 + stamp[:, 1]
    n = len(lay.names)
    nan = np.full((len(raw), n), np.nan)

    def field(point: int, name: str) -> NDArray[np.float64]:
        off, count = lay.arrays[point, name]
        if count == 0:
            return nan
        if count != n:
            raise NoFastPath(f"{full_topic}: {name} has {count} values for {n} names")
        return _view(raw, off, n, "<f8")

    if spec.layout == interface.JOINT_STATE:
        fields = {f: field(-1, f) for f in spec.fields.values()}
    elif spec.layout == interface.POINT:
        fields = {f: field(0, f) for f in spec.fields.values()}
    else:  # a window: every point at stamp + its time_from_start, message after message
        tfs = np.array([_u32(raw[0].tobytes(), o) * 1_000_000_000 + _u32(raw[0].tobytes(), o + 4) for o in lay.tfs])
        stamps = (stamps[:, None] + tfs[None, :]).reshape(-1)
        fields = {f: np.stack([field(p, f) for p in range(len(lay.tfs))], axis=1).reshape(-1, n)
                  for f in spec.fields.values()}
    keep = last_per_stamp(stamps)
    return TopicArrays(stamps[keep], lay.names, {f: v[keep] for f, v in fields.items()})


def read_topics(bag: Bag) -> tuple[dict[str, TopicArrays], dict[str, int]]:
    """Every aligned topic of the bag (by its table name) as arrays, and every topic's message count."""
    try:
        counts = bag.counts()
    except RunReadError as exc:
        raise NoFastPath(str(exc)) from None
    specs = {t.name: t for t in aligned_topics()}
    topics: dict[str, TopicArrays] = {}
    for full in sorted(counts):
        spec = specs.get(full.rsplit("/", 1)[-1])
        if spec is None or not counts[full]:
            continue
        got = topic_arrays(bag, full, spec)
        if got is not None:
            topics[spec.name] = got
    return topics, counts


def sim_time_order(file: Path | Bag, full_topic: str) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(log times, stamps) of a fixed-size stamped topic in the file's order."""
    raw, log = channel_records(file, full_topic)
    stamp = _view(raw, 4, 2, "<u4")
    return log, stamp[:, 0].astype(np.int64) * 1_000_000_000 + stamp[:, 1]


def few_messages(file: Path | Bag, full_topic: str, msgtype: str) -> list[tuple[int, Any]]:
    """(log time, message) of every message of `full_topic`, deserialised (for the few of a run)."""
    return [(log, STORE.deserialize_cdr(data, msgtype)) for log, data in channel_messages(file, full_topic)]
