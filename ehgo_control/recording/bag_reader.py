"""Read a recorded run into aligned numpy arrays, with rosbags (independent of the writer).

Messages are aligned on their header stamps (sim time). A bag left without its summary
by a SIGKILL is first recovered: its complete records are streamed into a new, indexed
bag under `<run>/recovered/`, which is then read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qarm_sim.ros_common import stamp_to_ns

Vec = NDArray[np.float64]


class RunReadError(Exception):
    """A recording that cannot be read; the message says what is wrong, in one line."""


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

    def param(self, node: str, name: str, default: Any) -> Any:
        """A recorded parameter of the node named `node` (in any namespace), else `default`."""
        for fqn, params in self.parameters.items():
            if fqn.endswith(f"/{node}") and name in params:
                return params[name]
        return default

    @property
    def period_s(self) -> float:
        """The sim's control period T."""
        return 1.0 / float(self.param("qarm_sim", "control_rate_hz", 500.0))


def _mcap_file(path: Path) -> Path:
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise RunReadError(f"{path}: no .mcap file in this folder")
        return files[0]
    if not path.exists():
        raise RunReadError(f"{path}: no such file")
    return path


def _check_magic(file: Path) -> None:
    with open(file, "rb") as f:
        head = f.read(8)
    if head != b"\x89MCAP0\r\n":
        raise RunReadError(f"{file}: not an MCAP file")


def readable_bag(path: Path) -> tuple[Path, bool]:
    """The .mcap of a run folder or file, checked; a copy recovered first if it was cut short.

    Returns the file to read and whether it is a recovered copy (see `recover`).
    """
    file = _mcap_file(path)
    _check_magic(file)
    if has_summary(file) and (file.parent / "metadata.yaml").exists():
        return file, False
    return next(recover(file).glob("*.mcap")), True


def has_summary(file: Path) -> bool:
    from mcap.reader import make_reader

    try:
        with open(file, "rb") as f:
            return make_reader(f).get_summary() is not None
    except Exception:
        return False


def recover(file: Path) -> Path:
    """Stream the complete records of an unfinished bag into `<dir>/recovered/`; return that dir.

    Messages and the metadata written as the run went (run_info at the start, each node's
    parameters) are kept, so a killed run's scenario and gains survive.
    """
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    from ehgo_control.recording.bag_writer import BagWriter

    out = file.parent / "recovered"
    writer = BagWriter(out)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(file, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Metadata) and record.name != "rosbag2":
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    if ch.topic not in writer.topics:
                        schema = schemas[ch.schema_id]
                        writer.add_topic(ch.topic, schema.name, [], schema_text=schema.data.decode(),
                                         qos_text=ch.metadata.get("offered_qos_profiles", ""))
                    writer.write(ch.topic, record.data, record.log_time, record.publish_time)
        except Exception:
            pass
    writer.close()
    return out


def read_metadata(file: Path) -> tuple[dict[str, str], dict[str, dict[str, Any]]]:
    from mcap.reader import make_reader

    run_info: dict[str, str] = {}
    params: dict[str, dict[str, Any]] = {}
    try:
        with open(file, "rb") as f:
            for meta in make_reader(f).iter_metadata():
                if meta.name == "run_info":
                    run_info.update(meta.metadata)
                elif meta.name.startswith("parameters:"):
                    params[meta.name.split(":", 1)[1]] = {k: json.loads(v) for k, v in meta.metadata.items()}
    except Exception:
        pass
    return run_info, params


@dataclass
class RefPoint:
    """One point of a reference window, shaped like a one-point JointTrajectory."""

    joint_names: list[str]
    point: Any

    @property
    def points(self) -> list[Any]:
        return [self.point]


def load_run(path: Path | str) -> RunData:
    """Read `path` (a run folder or an .mcap file) into arrays aligned on sim time."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    file, recovered = readable_bag(Path(path))
    bag_path = file.parent
    run_info, params = read_metadata(file)
    store = get_typestore(Stores.ROS2_JAZZY)
    series: dict[str, dict[int, Any]] = {}
    wanted = ("joint_states", "ground_truth", "reference", "controller_state", "observer_state", "diagnostics",
              "parameter_events")
    counts: dict[str, int] = {}
    diag: dict[str, str] = {}
    segments, newest = 1, -1  # the sim's newest ground_truth stamp in the present segment
    changes: list[dict[str, Any]] = []
    try:
        with AnyReader([bag_path], default_typestore=store) as reader:
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            names = {c.topic.rsplit("/", 1)[-1] for c in reader.connections if c.msgcount}
            if "controller_state" not in names:  # a controller of the user's: its commands are what it tells
                wanted = (*wanted, "joint_effort_cmd")
            cons = [c for c in reader.connections if c.topic.rsplit("/", 1)[-1] in wanted]
            for con, _t, raw in reader.messages(connections=cons):
                name = con.topic.rsplit("/", 1)[-1]
                msg = reader.deserialize(raw, con.msgtype)
                if name == "diagnostics":
                    for st in msg.status:
                        if st.name == "qarm_sim: interface":
                            diag = {kv.key: kv.value for kv in st.values}
                    continue
                if name == "parameter_events":  # timed by the sim's newest state when it was recorded
                    changes += [{**c, "sim_time": max(newest, 0) * 1e-9, "segment": segments}
                                for c in _parameter_changes(msg)]
                    continue
                stamp = stamp_to_ns(msg.header.stamp)
                if name == "ground_truth":
                    if stamp < newest:  # the sim was reset: keep only what follows
                        segments += 1
                        series = {}
                    newest = stamp
                elif segments > 1 and stamp > newest + 500_000_000:
                    continue  # from before the reset, still in flight when it happened
                if name == "reference":  # a window: every point is the reference at its own time
                    refs = series.setdefault(name, {})
                    for pt in msg.points:
                        refs[stamp_to_ns(msg.header.stamp) + stamp_to_ns(pt.time_from_start)] = RefPoint(
                            list(msg.joint_names), pt)
                    continue
                series.setdefault(name, {})[stamp_to_ns(msg.header.stamp)] = msg
    except RunReadError:
        raise
    except Exception as exc:
        raise RunReadError(f"{file}: cannot read the bag ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    missing = [w for w in wanted if w not in series and w not in ("diagnostics", "parameter_events")]
    needed = {"ground_truth", "reference", "joint_effort_cmd" if "joint_effort_cmd" in wanted else "controller_state"}
    if needed & set(missing):
        raise RunReadError(f"{file}: missing topic(s) {sorted(needed & set(missing))} needed for analysis")
    run = align_series(path, series, counts, run_info, params, diag, recovered, missing)
    run.segments, run.parameter_changes = segments, changes
    return run


PARAMETER_FIELDS = ("bool_value", "integer_value", "double_value", "string_value", "byte_array_value",
                    "bool_array_value", "integer_array_value", "double_array_value", "string_array_value")


def _parameter_changes(msg: Any) -> list[dict[str, Any]]:
    """A /parameter_events message as changes {node, name, value} (start-up declarations left out)."""
    out = []
    for p in msg.changed_parameters:
        kind = p.value.type  # rcl_interfaces/ParameterType: 1..9 as PARAMETER_FIELDS, 0 not set
        value = getattr(p.value, PARAMETER_FIELDS[kind - 1]) if 1 <= kind <= len(PARAMETER_FIELDS) else None
        out.append({"node": msg.node, "name": p.name, "value": value.tolist() if hasattr(value, "tolist") else value})
    return out


def align_series(path: Path, series: dict[str, dict[int, Any]], counts: dict[str, int], run_info: dict[str, str],
                 params: dict[str, dict[str, Any]], diag: dict[str, str] | None = None, recovered: bool = False,
                 missing: list[str] | None = None) -> RunData:
    """Messages by topic name and stamp -> RunData, the samples every needed topic has.

    The command side is controller_state (the shipped controllers: e1, e2, Gamma and u) or,
    for a controller that publishes only joint_effort_cmd, its effort as u (Gamma = u, e1 and e2
    NaN). Used by load_run on a bag and by the test plugin on messages held in memory.
    """
    command = "controller_state" if "controller_state" in series else "joint_effort_cmd"
    if command not in series:
        raise RunReadError(f"{path}: neither controller_state nor joint_effort_cmd was recorded")
    stamps = sorted(set(series[command]) & set(series["ground_truth"]) & set(series["reference"]))
    if not stamps:
        raise RunReadError(f"{path}: no sample has a command, ground truth and reference together")
    joints = list(series["ground_truth"][stamps[0]].joint_names)

    def by_name(names: list[str], values: Any) -> list[float]:
        index = {n: i for i, n in enumerate(names)}
        return [float(values[index[j]]) for j in joints]

    cols: dict[str, list[list[float]]] = {k: [] for k in (
        "y", "q", "qd", "qdd_prev", "r", "r_dot", "r_ddot", "e1", "e2", "u_raw", "u", "eta1", "eta2", "sigma_hat")}
    obs = series.get("observer_state", {})
    js = series.get("joint_states", {})
    # (topic, column, field of its one trajectory point): the stamped JointTrajectory topics.
    point_cols = [
        ("ground_truth", "q", "positions"), ("ground_truth", "qd", "velocities"),
        ("ground_truth", "qdd_prev", "accelerations"), ("reference", "r", "positions"),
        ("reference", "r_dot", "velocities"), ("reference", "r_ddot", "accelerations"),
    ]
    if command == "controller_state":
        point_cols += [("controller_state", "e1", "positions"), ("controller_state", "e2", "velocities"),
                       ("controller_state", "u_raw", "accelerations"), ("controller_state", "u", "effort")]
    nan = [np.nan] * len(joints)
    for s in stamps:
        for topic, col, attr in point_cols:
            msg = series[topic][s]
            cols[col].append(by_name(list(msg.joint_names), getattr(msg.points[0], attr)))
        if command == "joint_effort_cmd":
            c = series[command][s]
            u = by_name(list(c.name), c.effort)
            cols["u"].append(u)
            cols["u_raw"].append(u)
            cols["e1"].append(nan)
            cols["e2"].append(nan)
        o = obs.get(s)
        for col, attr in (("eta1", "position"), ("eta2", "velocity"), ("sigma_hat", "effort")):
            cols[col].append(by_name(list(o.name), getattr(o, attr)) if o is not None else nan)
        m = js.get(s)
        cols["y"].append(by_name(list(m.name), m.position) if m is not None else nan)
    arrays = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    t = (np.asarray(stamps, dtype=np.int64) - stamps[0]) * 1e-9 + stamps[0] * 1e-9
    aligned = set(stamps)
    lacking = [s for s in series["ground_truth"] if s <= stamps[-1] and s not in aligned]
    before = sum(1 for s in lacking if s < stamps[0])
    return RunData(path=path, joints=joints, t=t, counts=counts, run_info=run_info, parameters=params,
                   diagnostics=diag or {}, recovered=recovered, missing=missing or [],
                   unaligned=len(lacking) - before, unaligned_before=before, **arrays)


def _cdr_align(off: int, a: int) -> int:
    """CDR alignment, counted from the end of the 4-byte encapsulation header."""
    return 4 + (off - 4 + a - 1) // a * a


def _u32(payload: bytes, off: int) -> int:
    return int.from_bytes(payload[off:off + 4], "little")


def _joint_state_layout(payload: bytes) -> tuple[int, int, int]:
    """(end of the names, offset of the position doubles, joint count) of a CDR JointState."""
    off = 12 + 4 + _u32(payload, 12)  # past the stamp and frame_id
    off = _cdr_align(off, 4)
    names = _u32(payload, off)
    off += 4
    for _ in range(names):
        off = _cdr_align(off, 4)
        off += 4 + _u32(payload, off)
    names_end = off
    off = _cdr_align(off, 4)
    count = _u32(payload, off)
    return names_end, _cdr_align(off + 4, 8), count


def channel_payloads(file: Path, topic: str) -> np.ndarray:
    """Every payload of `topic` as rows of a (messages, size) uint8 array, when all have one size.

    Vectorised through the MCAP index: for each chunk, the channel's MessageIndex gives the
    offsets of its messages in the decompressed chunk, and numpy gathers them in one go, so
    no Python code runs per message. Raises RunReadError when sizes differ or the file has
    no index (use load_run, which recovers such files).
    """
    import zstandard
    from mcap.reader import make_reader

    with open(file, "rb") as f:
        summary = make_reader(f).get_summary()
        if summary is None:
            raise RunReadError(f"{file}: no summary (unfinished file); use load_run")
        ids = [c.id for c in summary.channels.values() if c.topic == topic]
        if not ids:
            return np.zeros((0, 0), dtype=np.uint8)
        cid = ids[0]
        rows: list[np.ndarray] = []
        size = -1
        dctx = zstandard.ZstdDecompressor()
        for ci in summary.chunk_indexes:
            if cid not in ci.message_index_offsets:
                continue
            f.seek(ci.message_index_offsets[cid])
            head = f.read(1 + 8 + 2 + 4)
            n_bytes = int.from_bytes(head[11:15], "little")
            pairs = np.frombuffer(f.read(n_bytes), dtype="<u8").reshape(-1, 2)
            f.seek(ci.chunk_start_offset)
            rec = f.read(ci.chunk_length)
            comp_len = int.from_bytes(rec[37:41], "little")
            comp = rec[41:41 + comp_len].decode()
            body = rec[41 + comp_len + 8:]
            if comp == "zstd":
                data = dctx.decompress(body, max_output_size=ci.uncompressed_size)
            elif comp == "":
                data = body
            else:
                raise RunReadError(f"{file}: chunk compression {comp!r} has no fast path; use load_run")
            buf = np.frombuffer(data, dtype=np.uint8)
            offs = pairs[:, 1].astype(np.int64)
            lengths = buf[offs[:, None] + 1 + np.arange(8)].copy().view("<u8")[:, 0].astype(np.int64)
            sizes = lengths - 22  # channel id, sequence, log time, publish time
            if len(sizes) and (size < 0):
                size = int(sizes[0])
            if np.any(sizes != size):
                raise RunReadError(f"{file}: {topic} messages differ in size; use load_run")
            start = offs + 1 + 8 + 22
            rows.append(buf[start[:, None] + np.arange(size)])
    return np.concatenate(rows) if rows else np.zeros((0, 0), dtype=np.uint8)


def joint_state_arrays(file: Path, topic: str = "/qarm/joint_states") -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and positions of every JointState on `topic`, from fixed-offset raw views.

    When every message has the same size and the same names (the sim's do), the positions sit
    at one offset, so they are viewed with numpy instead of being deserialised one by one.
    Otherwise RunReadError: use load_run.
    """
    raw = channel_payloads(file, topic)
    if raw.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0))
    names_end, pos_off, count = _joint_state_layout(raw[0].tobytes())
    if not (raw[:, 12:names_end] == raw[0, 12:names_end]).all():
        raise RunReadError(f"{file}: {topic} messages differ in their names; use load_run")
    stamp = np.ascontiguousarray(raw[:, 4:12]).view("<u4")
    stamp_ns = stamp[:, 0].astype(np.int64) * 1_000_000_000 + stamp[:, 1]
    positions = np.ascontiguousarray(raw[:, pos_off:pos_off + 8 * count]).view("<f8")
    order = np.argsort(stamp_ns, kind="stable")
    return stamp_ns[order], positions[order]
