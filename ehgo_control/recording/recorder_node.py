"""ROS 2 node `recorder`: records every topic of a namespace to a rosbag2 MCAP bag.

It mirrors the namespace raw (qarm_ros.topics.RawMirror: the CDR bytes as sent): the wire
interface's topics at once, then any other that appears under the namespace, plus the
interface's absolute ones (/clock, /parameter_events, /rosout). Log time is the receive time
and publish time the send time, both from the middleware. Each node's parameters and the
run's facts (scenario, package version, git commit, MJCF hash, start time) go into MCAP
metadata records. The sim starts one of these for every run; `parent_pid` makes it finish the
bag when that parent dies. It publishes, on `recorder_status`, the messages it holds per topic,
the newest stamp of each stamped topic, and the publishers it matched; on `recorder_progress`
how many of the arm's per-step messages it took (lockstep backpressure, qarm_ros.interface).
"""

from __future__ import annotations

import datetime as dt
import errno
import json
import os
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from std_msgs.msg import UInt64MultiArray

from ehgo_control.recording.bag_writer import BagWriter, DiskNearlyFull
from qarm_ros import interface
from qarm_ros.errors import UserError
from qarm_ros.interface import (
    LOOP_QOS_PARAM,
    MATCHED_KEY,
    PROGRESS_EVERY,
    PROGRESS_TOPIC,
    RECORDER_STATUS,
    STAMP_KEY,
    STAMPS_KEY,
    STOPPED_KEY,
    loop_qos_problem,
)
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_ros.params import declare_all
from qarm_ros.provenance import git_commit, utc_stamp
from qarm_ros.qos import latched_qos, node_loop_qos, qos_dict
from qarm_ros.topics import RawMirror, offered_default, publisher, relative_name
from qarm_sim.models import model_hash

PARAMS: dict[str, tuple[Any, str]] = {
    "output_dir": ("", "bag folder; empty: runs/<UTC time>_<scenario>/ under the working directory"),
    "scenario": ("manual", "scenario name, part of the default folder name and the metadata"),
    "run_info": ("{}", "JSON object of extra run facts, stored as metadata"),
    "parent_pid": (0, "finish the bag when this process dies (0: no watch)"),
    "nice": (0, "niceness (0-19) the recorder adds to itself once it has taken the loop's first message: it "
                "comes up at its parent's priority, not last of a run's processes, then yields to the loop"),
    "chunk_size": (262144, "MCAP chunk size in bytes (bounds the loss on SIGKILL)"),
    "flush_period_s": (0.5, "wall seconds between file flushes"),
    "max_file_duration_s": (300.0, "seconds of receive time per MCAP file, then the next (rosbag2's "
                                   "--max-bag-duration; it keeps the recorder's memory flat); 0: one file"),
    "loop_qos": LOOP_QOS_PARAM,
}
SUMMARY = "Records the namespace's topics to a rosbag2-compatible MCAP bag."
TICK_S = 0.05  # discovery and recorder_status: at this period while the graph comes up (at most
START_TICKS = 200  # 10 s, and until STEPPING messages of the loop's topics were taken),
STEPPING = 200
SLOW_TICKS = 10  # then every 10th (0.5 s): the loop's CPU is not spent on them


def default_output_dir(scenario: str) -> Path:
    return Path("runs") / f"{utc_stamp()}_{scenario}"


class DistinctStamps:
    """How many distinct header stamps a topic's messages carried: a state sent again, or a sample DDS
    delivers twice, counts once. Stamps come nearly in order (repairs are recent), so only the last
    WINDOW_NS of them are remembered: bounded memory for a run of hours."""

    WINDOW_NS = 10_000_000_000

    def __init__(self) -> None:
        self.count = 0
        self.newest = -1
        self.recent: set[int] = set()

    def add(self, stamp: int) -> None:
        if stamp in self.recent or stamp < self.newest - self.WINDOW_NS:
            return
        self.recent.add(stamp)
        self.count += 1
        if stamp > self.newest:
            self.newest = stamp
            if len(self.recent) > 8192:
                self.recent = {s for s in self.recent if s >= stamp - self.WINDOW_NS}


def header_stamp(data: bytes) -> int:
    """The header stamp (ns) of a CDR message that starts with a std_msgs/Header (or a Time)."""
    return int.from_bytes(data[4:8], "little", signed=True) * 1_000_000_000 + int.from_bytes(data[8:12], "little")


class RecorderNode(Node):
    raw_subscriptions = True  # serialized messages in, bytes to the bag; see make_executor

    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("recorder", namespace=namespace, parameter_overrides=overrides or [])
        p = declare_all(self, PARAMS, read_only=PARAMS)
        problem = loop_qos_problem(p["loop_qos"])
        if problem is None and not 0 <= int(p["nice"]) <= 19:
            problem = f"nice must be within 0..19, not {p['nice']}"
        if problem is None and not float(p["max_file_duration_s"]) >= 0:
            problem = f"max_file_duration_s must be >= 0 (0: one file), not {p['max_file_duration_s']}"
        if problem:
            raise UserError(f"recorder: {problem}")
        out = Path(p["output_dir"]) if p["output_dir"] else default_output_dir(p["scenario"])
        self.writer: BagWriter | None = BagWriter(out, int(p["chunk_size"]), float(p["flush_period_s"]),
                                                   float(p["max_file_duration_s"]))
        self.get_logger().info(f"recording to {self.writer.directory}/ (from {self.writer.path.name})")
        self.parent_pid = int(p["parent_pid"])
        self.nice_due = int(p["nice"])
        self.param_nodes: set[str] = set()
        self.failed: str | None = None
        self._write_run_info(p)
        # Backpressure for the sim's lockstep: how many of its per-step messages were taken.
        self.progress_slots = {self.resolve_topic_name(t): i for i, t in enumerate(interface.progress_topics())}
        self.taken = [0] * len(self.progress_slots)
        self.newest: dict[str, int] = {}  # the newest header stamp of each stamped topic
        self.distinct: dict[str, DistinctStamps] = {}  # how many stamps of each stamped topic
        self.pub_progress = publisher(self, PROGRESS_TOPIC)
        self.pub_status = publisher(self, "recorder_status")
        self.mirror = RawMirror(self, self._open)
        self.ticks = 0
        self.starting = True  # quick ticks, until the loop steps or START_TICKS passed (then for good)
        self.taken_at_tick = self.taken_at_status = 0  # sum(taken) at the last tick, at the last status
        self.create_timer(TICK_S, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _write_run_info(self, p: dict[str, Any]) -> None:
        try:
            version = metadata.version("qarm_ehgo")
        except metadata.PackageNotFoundError:
            version = "unknown"
        info = {
            "scenario": p["scenario"], "package_version": version, "git_commit": git_commit(),
            "mjcf_sha256": model_hash(), "start_time_utc": dt.datetime.now(dt.timezone.utc).isoformat(),
            "namespace": self.get_namespace(),
        }
        try:
            extra = {**json.loads(os.environ.get("QARM_EHGO_RUN_INFO", "{}")), **json.loads(p["run_info"])}
            if isinstance(extra, dict):
                info.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in extra.items()})
        except json.JSONDecodeError:
            self.get_logger().warning("run_info is not a JSON object; ignored")
        self._guard(lambda w: w.add_metadata("run_info", info))

    # -- topics ----------------------------------------------------------------------------
    def _open(self, topic: str, type_name: str, latched: bool, offered: list[Any] | None) -> Any:
        """A bag channel for `topic`, and the callback that writes its messages (None if it cannot)."""
        if self.writer is None:
            return None
        rel = relative_name(self, topic)
        default = latched_qos() if latched else offered_default(rel, node_loop_qos(self))
        qos_list = [qos_dict(q) for q in offered] if offered else [qos_dict(default)]
        if not self._guard(lambda w: w.add_topic(topic, type_name, qos_list)):
            return None
        slot = self.progress_slots.get(topic)
        try:
            stamped = interface.topic(rel).stamped
        except KeyError:
            stamped = False

        def callback(data: bytes, info: dict[str, int], topic: str = topic) -> None:
            self._guard(lambda w: w.write(topic, data, int(info["received_timestamp"]),
                                          int(info["source_timestamp"])))
            if stamped:
                stamp = header_stamp(data)
                self.newest[topic] = max(self.newest.get(topic, -1), stamp)
                self.distinct.setdefault(topic, DistinctStamps()).add(stamp)
            if slot is not None:
                self._taken(slot)

        return callback

    def _taken(self, slot: int) -> None:
        self.taken[slot] += 1
        if sum(self.taken) % PROGRESS_EVERY == 0:
            self.pub_progress.publish(UInt64MultiArray(data=list(self.taken)))

    def _tick(self) -> None:
        """Discover and say what is matched: every TICK_S while the run starts (the sim and the runner wait
        on it, so each tick of latency is start-up time), every SLOW_TICKS once the loop steps; the counts
        also at the first tick after the loop's topics stopped coming (the end of a lockstep run, a pause:
        the runner waits on them then)."""
        self.ticks += 1
        taken = sum(self.taken)
        if self.nice_due and taken:
            os.nice(self.nice_due)
            self.nice_due = 0
        self.starting = self.starting and self.ticks <= START_TICKS and taken < STEPPING
        if self.starting or self.ticks % SLOW_TICKS == 0:
            self._discover()
            self._status()
        elif taken == self.taken_at_tick != self.taken_at_status:
            self._status()
        self.taken_at_tick = taken

    def _discover(self) -> None:
        if self.parent_pid and os.getppid() != self.parent_pid:
            self.get_logger().warning("parent process is gone: finishing the bag")
            self.close()
            os._exit(0)
        self.mirror.discover()
        ns = self.get_namespace().rstrip("/") + "/"
        for name, node_ns in self.get_node_names_and_namespaces():
            fqn = f"{node_ns.rstrip('/')}/{name}"
            if node_ns.rstrip("/") + "/" == ns and fqn not in self.param_nodes and name != "recorder":
                self.param_nodes.add(fqn)
                self._fetch_parameters(fqn)

    def _fetch_parameters(self, fqn: str) -> None:
        lister = self.create_client(ListParameters, f"{fqn}/list_parameters")
        getter = self.create_client(GetParameters, f"{fqn}/get_parameters")

        def got_names(future: Any) -> None:
            names = list(future.result().result.names) if future.result() else []
            req = GetParameters.Request(names=names)
            getter.call_async(req).add_done_callback(lambda f: got_values(names, f))

        def got_values(names: list[str], future: Any) -> None:
            values = future.result().values if future.result() else []
            data = {n: json.dumps(parameter_value_to_python(v), default=str)
                    for n, v in zip(names, values, strict=False)}
            self._guard(lambda w: w.add_metadata(f"parameters:{fqn}", data))

        lister.call_async(ListParameters.Request()).add_done_callback(got_names)

    # -- writing ---------------------------------------------------------------------------
    def _guard(self, action: Any) -> bool:
        """Run a write; when the disk is (nearly) full, or on any OS error, stop recording, loudly, once.

        Nearly full (bag_writer.DiskNearlyFull: under the writer's reserve) the bag is finished, so every
        reader opens it as it is; full, or another error, it is left as written (analysis recovers it).
        """
        if self.writer is None:
            return False
        try:
            action(self.writer)
            return True
        except OSError as exc:
            writer, self.writer = self.writer, None
            finished = False
            if isinstance(exc, DiskNearlyFull):
                try:
                    writer.close()
                    finished = True
                except OSError:
                    writer.abort()
            else:
                writer.abort()
            reason = exc.strerror if isinstance(exc, DiskNearlyFull) else (
                "disk full" if exc.errno == errno.ENOSPC else exc.strerror or str(exc))
            newest = max(self.newest.values(), default=0) * 1e-9
            self.failed = (f"recording stopped at sim time {newest:.3f} s: {reason} ({writer.path}); the bag is "
                           + ("finished up to there" if finished else "as written (analysis recovers it)"))
            self.get_logger().error(self.failed + "; the rest of the system keeps running")
            return False

    def _status(self) -> None:
        self.taken_at_status = sum(self.taken)
        st = DiagnosticStatus(name=RECORDER_STATUS, hardware_id="qarm_ehgo")
        if self.writer is None:
            st.level, st.message = DiagnosticStatus.ERROR, self.failed or "not recording"
            st.values = [KeyValue(key=STOPPED_KEY, value=self.failed or "not recording")]
        else:
            st.level, st.message = DiagnosticStatus.OK, str(self.writer.path)
            st.values = [KeyValue(key=k, value=str(v)) for k, v in self.writer.counts().items()]
            st.values += [KeyValue(key=f"{STAMP_KEY}{t}", value=str(s)) for t, s in self.newest.items()]
            st.values += [KeyValue(key=f"{STAMPS_KEY}{t}", value=str(d.count)) for t, d in self.distinct.items()]
            # Publishers matched from this side: a sample sent before that can be lost.
            st.values += [KeyValue(key=f"{MATCHED_KEY}{t}", value=str(n)) for t, n in self.mirror.matched().items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_status.publish(arr)

    def close(self) -> None:
        if self.writer is not None:
            folder, files = self.writer.directory, len(self.writer.files)
            if self._guard(lambda w: w.close()):
                print(f"[recorder] bag finished: {folder}/ ({files} file{'s' if files > 1 else ''})",
                      file=sys.stderr)
            self.writer = None


def main(argv: list[str] | None = None) -> int:
    return run_node("recorder", SUMMARY, PARAMS, RecorderNode, argv)


if __name__ == "__main__":
    exit_process(main())
