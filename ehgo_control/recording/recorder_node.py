"""ROS 2 node `recorder`: records every topic of a namespace to a rosbag2 MCAP bag.

It subscribes raw (the CDR bytes as sent) to the experiment's known topics at once,
then to any other topic that appears under its namespace, plus /clock,
/parameter_events and /rosout. Log time is the receive time and publish time the send
time, both from the middleware. Each node's parameters and the run's facts (scenario,
package version, git commit, MJCF hash, start time) go into MCAP metadata records.
The sim starts one of these for every run; `parent_pid` makes it finish the bag when
that parent dies. It publishes its per-topic counts on `recorder_status`.
"""

from __future__ import annotations

import datetime as dt
import errno
import importlib
import json
import os
import subprocess
import sys
from collections.abc import Container, Iterator
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64MultiArray

from ehgo_control.recording.bag_writer import BagWriter
from qarm_sim.recorder_supervisor import PROGRESS_EVERY, PROGRESS_OF, PROGRESS_TOPIC
from qarm_sim.ros_common import DEFAULT_NAMESPACE, declare_all, reliable_qos, run_node
from qarm_sim.sim_visuals import description_qos

PARAMS: dict[str, tuple[Any, str]] = {
    "output_dir": ("", "bag folder; empty: runs/<UTC time>_<scenario>/ under the working directory"),
    "scenario": ("manual", "scenario name, part of the default folder name and the metadata"),
    "run_info": ("{}", "JSON object of extra run facts, stored as metadata"),
    "parent_pid": (0, "finish the bag when this process dies (0: no watch)"),
    "chunk_size": (262144, "MCAP chunk size in bytes (bounds the loss on SIGKILL)"),
    "flush_period_s": (0.5, "wall seconds between file flushes"),
}
SUMMARY = "Records the namespace's topics to a rosbag2-compatible MCAP bag."

KNOWN_TOPICS = {
    "joint_states": "sensor_msgs/msg/JointState",
    "ground_truth": "trajectory_msgs/msg/JointTrajectory",
    "pwm_duty": "sensor_msgs/msg/JointState",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "joint_effort_cmd": "sensor_msgs/msg/JointState",
    "joint_position_cmd": "std_msgs/msg/Float64MultiArray",
    "gripper_cmd": "std_msgs/msg/Float64",
    "led_cmd": "std_msgs/msg/Float64MultiArray",
    "disturbance_cmd": "sensor_msgs/msg/JointState",
    "observer_state": "sensor_msgs/msg/JointState",
    "controller_state": "trajectory_msgs/msg/JointTrajectory",
    "controller_status": "diagnostic_msgs/msg/DiagnosticArray",
    "reference": "trajectory_msgs/msg/JointTrajectory",
    "robot_markers": "visualization_msgs/msg/MarkerArray",
    "robot_description": "std_msgs/msg/String",
    "sigma_true": "sensor_msgs/msg/JointState",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    "/rosout": "rcl_interfaces/msg/Log",
}
SKIP = {"recorder_status"}
LATCHED = {"robot_description"}  # transient local: published once, before the recorder starts


GLOBAL_TOPICS = ("/clock", "/parameter_events", "/rosout")


def new_topics(node: Node, seen: Container[str], skip: Container[str] = SKIP) -> Iterator[tuple[str, str, list[Any]]]:
    """Topics of the node's namespace (and GLOBAL_TOPICS) not in `seen`: (name, type, offered QoS)."""
    ns = node.get_namespace().rstrip("/") + "/"
    for topic, types in node.get_topic_names_and_types():
        rel = topic[len(ns):] if topic.startswith(ns) else None
        if topic in seen or rel in skip or not types:
            continue
        if rel is None and topic not in GLOBAL_TOPICS:
            continue
        yield topic, types[0], [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]


def subscription_qos(latched: bool, offered: list[Any] | None) -> QoSProfile:
    """KEEP_ALL reliable (best effort if every publisher is); transient local for a latched topic."""
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
    if offered and all(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in offered):
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    if latched:
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def is_latched(relative: str, offered: list[Any] | None) -> bool:
    return relative in LATCHED or bool(offered and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                         for q in offered))


def relative_name(node: Node, topic: str) -> str:
    ns = node.get_namespace().rstrip("/") + "/"
    return topic[len(ns):] if topic.startswith(ns) else topic


def msg_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def qos_dict(qos: Any) -> dict[str, Any]:
    def dur(d: Any) -> dict[str, int]:
        ns = int(d.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {
        "history": qos.history.name.lower(), "depth": int(qos.depth),
        "reliability": qos.reliability.name.lower(), "durability": qos.durability.name.lower(),
        "deadline": dur(qos.deadline), "lifespan": dur(qos.lifespan), "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": dur(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def git_commit(*dirs: str | Path) -> str:
    """HEAD of the first of `dirs` (default: $QARM_EHGO_REPO, the working directory) in git."""
    for cwd in dirs or (os.environ.get("QARM_EHGO_REPO", ""), os.getcwd()):
        if not cwd:
            continue
        try:
            out = subprocess.run(["git", "-C", str(cwd), "rev-parse", "HEAD"], capture_output=True, text=True,
                                 timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if out.returncode == 0:
            return out.stdout.strip()
    return "unknown"


def default_output_dir(scenario: str) -> Path:
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"{stamp}_{scenario}"


class RecorderNode(Node):
    raw_subscriptions = True  # serialized messages in, bytes to the bag; see make_executor

    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("recorder", namespace=namespace, parameter_overrides=overrides or [])
        declare_all(self, PARAMS, read_only=PARAMS)
        p = {n: self.get_parameter(n).value for n in PARAMS}
        out = Path(p["output_dir"]) if p["output_dir"] else default_output_dir(p["scenario"])
        self.writer: BagWriter | None = BagWriter(out, int(p["chunk_size"]), float(p["flush_period_s"]))
        self.get_logger().info(f"recording to {self.writer.path}")
        self.parent_pid = int(p["parent_pid"])
        self.subs: dict[str, Any] = {}
        self.param_nodes: set[str] = set()
        self.failed: str | None = None
        self._write_run_info(p)
        # Backpressure for the sim's lockstep: how many of its per-step messages were taken.
        self.progress_slots = {self.resolve_topic_name(t): i for i, t in enumerate(PROGRESS_OF)}
        self.taken = [0] * len(PROGRESS_OF)
        self.pub_progress = self.create_publisher(UInt64MultiArray, PROGRESS_TOPIC, reliable_qos(10))
        for rel, type_name in KNOWN_TOPICS.items():
            self._subscribe(self.resolve_topic_name(rel), type_name, None)
        self.pub_status = self.create_publisher(DiagnosticArray, "recorder_status", reliable_qos(10))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.5, self._discover, clock=steady)
        self.create_timer(0.5, self._status, clock=steady)

    def _write_run_info(self, p: dict[str, Any]) -> None:
        from importlib import metadata

        from qarm_sim.twin import model_hash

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

    # -- subscriptions ---------------------------------------------------------------------
    def _subscribe(self, topic: str, type_name: str, offered: list[Any] | None) -> None:
        if topic in self.subs or self.writer is None:
            return
        try:
            cls = msg_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f"cannot record {topic}: unknown message type {type_name}")
            self.subs[topic] = None
            return
        # KEEP_ALL: a sample the recorder has not taken yet is never dropped on its side; the
        # sim's lockstep holds on the progress it reports (recorder_supervisor), so none is lost.
        latched = is_latched(relative_name(self, topic), offered)
        qos = subscription_qos(latched, offered)
        default = description_qos() if latched else reliable_qos(100)  # what the sim offers
        qos_list = [qos_dict(q) for q in offered] if offered else [qos_dict(default)]
        if not self._guard(lambda w: w.add_topic(topic, type_name, qos_list)):
            return

        slot = self.progress_slots.get(topic)

        def callback(data: bytes, info: dict[str, int], topic: str = topic) -> None:
            self._guard(lambda w: w.write(topic, data, int(info["received_timestamp"]),
                                          int(info["source_timestamp"])))
            if slot is not None:
                self._taken(slot)

        self.subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)

    def _taken(self, slot: int) -> None:
        self.taken[slot] += 1
        if sum(self.taken) % PROGRESS_EVERY == 0:
            self.pub_progress.publish(UInt64MultiArray(data=list(self.taken)))

    def _discover(self) -> None:
        if self.parent_pid and os.getppid() != self.parent_pid:
            self.get_logger().warning("parent process is gone: finishing the bag")
            self.close()
            os._exit(0)
        for topic, type_name, offered in new_topics(self, self.subs):
            self._subscribe(topic, type_name, offered)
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
            from rclpy.parameter import parameter_value_to_python

            values = future.result().values if future.result() else []
            data = {n: json.dumps(parameter_value_to_python(v), default=str)
                    for n, v in zip(names, values, strict=False)}
            self._guard(lambda w: w.add_metadata(f"parameters:{fqn}", data))

        lister.call_async(ListParameters.Request()).add_done_callback(got_names)

    # -- writing ---------------------------------------------------------------------------
    def _guard(self, action: Any) -> bool:
        """Run a write; on a full disk (or any OS error) stop recording, loudly, once."""
        if self.writer is None:
            return False
        try:
            action(self.writer)
            return True
        except OSError as exc:
            reason = "disk full" if exc.errno == errno.ENOSPC else exc.strerror or str(exc)
            self.failed = f"recording stopped: {reason} ({self.writer.path})"
            self.get_logger().error(self.failed + "; the rest of the system keeps running")
            self.writer.abort()
            self.writer = None
            return False

    def _status(self) -> None:
        st = DiagnosticStatus(name="recorder", hardware_id="qarm_ehgo")
        if self.writer is None:
            st.level, st.message = DiagnosticStatus.ERROR, self.failed or "not recording"
        else:
            st.level, st.message = DiagnosticStatus.OK, str(self.writer.path)
            st.values = [KeyValue(key=k, value=str(v)) for k, v in self.writer.counts().items()]
            # Publishers matched from this side: a sample sent before that can be lost.
            st.values += [KeyValue(key=f"matched:{t}", value=str(s.get_publisher_count()))
                          for t, s in self.subs.items() if s is not None]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_status.publish(arr)

    def close(self) -> None:
        if self.writer is not None:
            path = self.writer.path
            if self._guard(lambda w: w.close()):
                print(f"[recorder] bag finished: {path}", file=sys.stderr)
            self.writer = None


def main(argv: list[str] | None = None) -> int:
    return run_node("recorder", SUMMARY, PARAMS, RecorderNode, argv)


if __name__ == "__main__":
    sys.exit(main())
