"""The recorder: round trip through rosbags and mcap, no loss, SIGKILL recovery, a full disk."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from ehgo_control.recording.mcap_files import has_summary, recover
from ehgo_control.recording.recorder_node import RecorderNode
from ehgo_control.testing.harness import ros_session

STORE = get_typestore(Stores.ROS2_JAZZY)


def make_msg(k: int) -> JointState:
    m = JointState(name=["base_joint", "shoulder_joint"], position=[k * 1e-3, -k * 2e-3],
                   velocity=[float(k), 0.5], effort=[] if k % 3 else [1.0, 2.0])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 2_000_000, 1_000_000_000)
    return m


def record(ros, folder: Path, count: int) -> tuple[RecorderNode, int]:
    rec = ros.add(RecorderNode([Parameter("output_dir", value=str(folder))]))
    src = ros.add(Node("source", namespace="qarm"))
    pub = src.create_publisher(JointState, "joint_states", 1000)
    ros.wait_matched(pub, 1)
    ros.wait_matched(rec.mirror.subs["/qarm/joint_states"], 1)  # both sides, or the first message can be lost
    def taken() -> int:
        return rec.writer.counts().get("/qarm/joint_states", 0) if rec.writer is not None else count

    for k in range(count):  # paced by what the recorder took: never more than 500 ahead (depth 1000)
        ros.spin_until(lambda k=k: taken() >= k - 500, 30, "the recorder to keep up")
        pub.publish(make_msg(k))
    ros.spin_until(lambda: taken() >= count, 30, "the recorder to take every message")
    return rec, count


def test_round_trip_with_rosbags_and_mcap_and_no_loss(ros, tmp_path):
    folder = tmp_path / "bag"
    rec, n = record(ros, folder, 1500)
    rec.close()
    assert (folder / "metadata.yaml").is_file()
    with AnyReader([folder], default_typestore=STORE) as reader:
        con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
        assert con[0].msgcount == n
        got = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages(connections=con)]
    for k, m in enumerate(got):
        want = make_msg(k)
        assert list(m.position) == list(want.position)
        assert list(m.effort) == list(want.effort)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (want.header.stamp.sec, want.header.stamp.nanosec)
    file = next(folder.glob("*.mcap"))
    with open(file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and reader.get_header().profile == "ros2"
        schema = next(s for s in summary.schemas.values() if s.name == "sensor_msgs/msg/JointState")
        assert schema.encoding == "ros2msg" and b"MSG: std_msgs/Header" in schema.data
        channel = next(c for c in summary.channels.values() if c.topic == "/qarm/joint_states")
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        assert "reliability: reliable" in channel.metadata["offered_qos_profiles"]
        seq = []
        for _s, _ch, msg in reader.iter_messages(topics=["/qarm/joint_states"]):
            m = deserialize_message(msg.data, JointState)
            seq.append(msg.sequence)
            assert list(m.position) == list(make_msg(msg.sequence).position)
            assert msg.log_time >= msg.publish_time > 0
    assert seq == list(range(n))
    with open(file, "rb") as f:
        meta = {m.name for m in make_reader(f).iter_metadata()}
    assert {"run_info", "rosbag2"} <= meta


def taken_by_status(msgs: list, topic: str = "/qarm/joint_states") -> int:
    """Messages of `topic` the recorder reports on recorder_status as taken (latest report)."""
    for arr in reversed(msgs):
        for st in arr.status:
            for kv in st.values:
                if kv.key == topic:
                    return int(kv.value)
    return 0


@pytest.mark.parametrize(("flush_period_s", "kept"), [(0.0, "all"), (1e6, "none")])
def test_sigkill_keeps_every_message_taken_before_the_last_flush(tmp_path, flush_period_s, kept):
    """The bound on a SIGKILL's loss is the flush period (0.5 s by default): flushing after every
    write keeps every message the recorder had taken; never flushing keeps none of an open chunk."""
    folder = tmp_path / "killed"
    count = 800  # < the publisher's depth (1000): none can be dropped before the recorder takes it
    proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.recording.recorder_node", "--ros-args",
                             "-p", f"output_dir:={folder}", "-p", f"flush_period_s:={flush_period_s}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with ros_session() as ros:
            node = ros.add(Node("source", namespace="qarm"))
            status: list[DiagnosticArray] = []
            node.create_subscription(DiagnosticArray, "recorder_status", status.append, 10)
            pub = node.create_publisher(JointState, "joint_states", 1000)
            ros.wait_matched(pub, 1, 30)
            ros.spin_until(lambda: bool(status), 30, "the recorder's first status")
            for k in range(count):
                pub.publish(make_msg(k))
            ros.spin_until(lambda: taken_by_status(status) >= count, 30, "the recorder to take every message")
            proc.send_signal(signal.SIGKILL)
            proc.wait()
    finally:
        proc.kill()
    file = next(folder.glob("*.mcap"))
    assert not has_summary(file)
    out = recover([file])
    with AnyReader([out], default_typestore=STORE) as reader:
        con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
        got = [reader.deserialize(raw, c.msgtype).velocity[0] for c, _t, raw in reader.messages(connections=con)]
    if kept == "all":
        assert [int(v) for v in got] == list(range(count))  # every message taken, in order
    else:
        assert got == []  # the open chunk was never flushed: what a flush period bounds


def test_a_full_disk_stops_the_recording_loudly_and_nothing_else(ros, tmp_path):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    folder = tmp_path / "full"
    folder.mkdir()
    (folder / "full_0.mcap").symlink_to("/dev/full")
    rec = ros.add(RecorderNode([Parameter("output_dir", value=str(folder)), Parameter("flush_period_s", value=0.0)]))
    src = ros.add(Node("source", namespace="qarm"))
    pub = src.create_publisher(JointState, "joint_states", 1000)
    if rec.writer is not None:
        ros.wait_matched(pub, 1)
    for k in range(500):
        pub.publish(make_msg(k))
        ros.executor.spin_once(timeout_sec=0.0)
    ros.spin_until(lambda: rec.writer is None, 20, "the recorder to notice the full disk")
    assert rec.failed is not None and "disk full" in rec.failed
    # The node is still alive: it goes on answering (its status says why it stopped recording).
    pub.publish(make_msg(500))
    ros.spin_until(lambda: rec.failed is not None and rec.context.ok(), 5, "the recorder to stay up")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finish_the_bag(tmp_path, sig):
    folder = tmp_path / "bag"
    proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.recording.recorder_node", "--ros-args",
                             "-p", f"output_dir:={folder}"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    rclpy.init()
    node = Node("status_probe", namespace="qarm")
    got: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, "recorder_status", got.append, 10)
    end = time.monotonic() + 30
    while not got and time.monotonic() < end:  # the recorder is spinning once it reports
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    assert got, "the recorder never reported"
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert (folder / "metadata.yaml").is_file()
    assert has_summary(next(folder.glob("*.mcap")))
