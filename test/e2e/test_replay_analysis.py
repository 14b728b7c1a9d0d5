"""Replay and analysis of recordings: delivery in order, offline observer, metrics, bad files."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from conftest import REPO
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ehgo_control.analysis.metrics import check_claims, missing_samples, tracking_metrics, true_sigma
from ehgo_control.analysis.replay import replay
from ehgo_control.recording.bag_reader import load_run
from ehgo_control.recording.bag_writer import BagWriter
from ehgo_control.recording.cdr_views import Bag
from ehgo_control.recording.mcap_files import RunReadError

JOINTS = ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"]


def synthetic_bag(folder: Path, n: int = 300, chunk_size: int = 256 * 1024) -> None:
    w = BagWriter(folder, chunk_size=chunk_size)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [])
    w.add_topic("/qarm/joint_states", "sensor_msgs/msg/JointState", [])
    for k in range(n):
        stamp_ns = k * 2_000_000
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        w.write("/clock", serialize_message(c), 1000 + 2 * k, 1000 + 2 * k)
        js = JointState(name=JOINTS, position=[float(k), 0.0, 0.0, 0.0], velocity=[0.0] * 4, effort=[0.0] * 4)
        js.header.stamp = c.clock
        w.write("/qarm/joint_states", serialize_message(js), 1001 + 2 * k, 1001 + 2 * k)
    w.close()


def test_replay_delivers_every_message_in_order(tmp_path):
    folder = tmp_path / "syn"
    synthetic_bag(folder)
    rclpy.init()
    node = Node("listener", namespace="qarm")
    got: list[float] = []
    clocks: list[int] = []
    node.create_subscription(JointState, "joint_states", lambda m: got.append(m.position[0]), 1000)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.nanosec), 1000)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.01)

    th = threading.Thread(target=spin)
    th.start()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.analysis.replay", str(folder), "--rate", "2",
                                 "--wait", "30"],  # until matched: discovery on a busy machine
                                stdout=subprocess.PIPE, text=True)
        out, _ = proc.communicate(timeout=60)
        end = time.monotonic() + 10
        while len(got) < 300 and time.monotonic() < end:
            time.sleep(0.05)
    finally:
        stop.set()
        th.join()
        node.destroy_node()
        rclpy.try_shutdown()
    assert proc.returncode == 0
    assert got == [float(k) for k in range(300)]
    assert len(clocks) == 300
    assert "/qarm/joint_states: 300" in out


def test_fast_joint_state_reader_matches_deserialisation(tmp_path):
    from ehgo_control.recording.cdr_views import joint_state_arrays

    folder = tmp_path / "syn"
    synthetic_bag(folder, n=1200, chunk_size=4096)  # many chunks
    stamps, pos = joint_state_arrays(next(folder.glob("*.mcap")))
    assert pos.shape == (1200, 4)
    assert np.array_equal(pos[:, 0], np.arange(1200, dtype=float))
    assert np.array_equal(stamps, np.arange(1200) * 2_000_000)


@pytest.mark.parametrize("rate", [1.0, 4.0])
def test_replay_paces_by_sim_time(tmp_path, monkeypatch, rate):
    """On a clock that moves only when replay sleeps, what it sleeps is the sim time over the rate."""
    import ehgo_control.analysis.replay as replay_module

    folder = tmp_path / "syn"
    synthetic_bag(folder, n=250)  # 0.498 s of sim time between the first and the last message
    clock = {"now": 1000.0}
    slept: list[float] = []

    def sleep(dt: float) -> None:
        slept.append(dt)
        clock["now"] += dt

    fake = type("FakeTime", (), {"monotonic": staticmethod(lambda: clock["now"]), "sleep": staticmethod(sleep)})
    monkeypatch.setattr(replay_module, "time", fake)
    counts = replay(folder, rate=rate, quiet=True, wait_s=0.0)
    assert counts["/qarm/joint_states"] == 250
    assert sum(slept) == pytest.approx(0.498 / rate, abs=1e-6)


def test_metrics_on_a_synthetic_run_with_known_errors():
    t = np.arange(0, 4, 0.002)
    n = len(t)
    r = np.zeros((n, 4))
    r[:, 1] = 0.2
    q = r.copy()
    q[:, 0] += 0.004 * np.sin(2 * np.pi * t)  # a known 4 mrad error on the base
    qd = np.zeros((n, 4))
    eta2 = qd + 0.1
    sigma = np.ones((n, 4))
    sigma_hat = sigma + 0.5
    u = np.zeros((n, 4))
    u_raw = u.copy()
    u_raw[:100, 2] = 20.0  # saturated for 100 of 2000 samples, inside the transient
    m = tracking_metrics(JOINTS, t, q, r, qd, eta2, sigma, sigma_hat, u, u_raw, np.array([15, 15, 7, 4.0]),
                         from_t=0.0, radius=0.1)
    assert m["joint_error_max_rad"]["base_joint"] == pytest.approx(0.004, rel=1e-4)
    assert m["joint_error_rms_rad"]["base_joint"] == pytest.approx(0.004 / np.sqrt(2), rel=1e-3)
    assert m["joint_error_max_rad"]["shoulder_joint"] == 0.0
    # Base error 4 mrad at a reach of FK(0, 0.2, 0) radius -> tool error = reach * 0.004.
    from qarm_sim import kinematics

    reach = np.hypot(*kinematics.forward([0, 0.2, 0, 0])[:2])
    assert m["ee_error_max_m"] == pytest.approx(reach * 0.004, rel=1e-3)
    assert m["ee_error_max_pct"] == pytest.approx(100 * reach * 0.004 / 0.1, rel=1e-3)
    assert m["velocity_estimate_error_rms"]["arm_joint"] == pytest.approx(0.1)
    assert m["sigma_estimate_error_rms"]["arm_joint"] == pytest.approx(0.5)
    assert m["saturation_fraction"]["arm_joint"] == pytest.approx(100 / n)
    rows = check_claims(m, {"joint_error_max_rad": 0.01, "ee_error_max_m": 0.001})
    assert [r_["pass"] for r_ in rows] == [True, False]


def test_true_sigma_uses_the_command_of_the_period_and_never_pairs_across_a_gap():
    qdd = np.array([[0.0], [2.0], [4.0], [6.0], [8.0]])
    u = np.array([[1.0], [3.0], [0.0], [5.0], [7.0]])
    t = np.array([0.0, 0.002, 0.004, 0.010, 0.012])  # two samples lost after 0.004
    s = true_sigma(t, qdd, u, np.array([0.5]), 0.002)
    assert np.isnan(s[0, 0]) and np.isnan(s[3, 0])
    assert s[1, 0] == pytest.approx(2.0 - 1.0 / 0.5)
    assert s[2, 0] == pytest.approx(4.0 - 3.0 / 0.5)
    assert s[4, 0] == pytest.approx(8.0 - 5.0 / 0.5)
    assert missing_samples(t, 0.002) == 2


def test_not_mcap_and_missing_topics_are_clear_errors(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_text("hello")
    with pytest.raises(RunReadError, match="not an MCAP file"):
        load_run(bad)
    folder = tmp_path / "syn"
    synthetic_bag(folder, n=10)
    with pytest.raises(RunReadError, match="missing topic"):
        load_run(folder)
    out = subprocess.run([sys.executable, "-m", "ehgo_control.analysis.analyze", str(bad)],
                         capture_output=True, text=True)
    assert out.returncode == 1 and "Traceback" not in out.stderr and "not an MCAP file" in out.stderr


def test_replay_into_another_namespace_without_the_commands_drives_a_live_controller(tmp_path, qarm_ros):
    """replay_run --exclude the controller's topics --namespace /arm9: a controller started there
    answers the recorded states; none of the recorded commands is republished."""
    from ehgo_control.testing.harness import controller_node
    from qarm_ros.qos import reliable_qos
    from qarm_ros.stamps import stamp_to_ns

    repo = REPO
    run = tmp_path / "run"
    res = subprocess.run([str(repo / "scripts" / "run_experiment"), "--scenario", "nominal", "--duration", "1.5",
                          "--out", str(run), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-1500:]
    ctl = qarm_ros.add(controller_node("ehgo", "tuned", {}, namespace="arm9", wait_for_reference=False))
    probe = qarm_ros.add(Node("cmd_probe", namespace="arm9"))
    cmds: list[int] = []
    sub = probe.create_subscription(JointState, "joint_effort_cmd", lambda m: cmds.append(stamp_to_ns(m.header.stamp)),
                                    reliable_qos(1000))
    replayer = subprocess.Popen([str(repo / "scripts" / "replay_run"), str(run), "--namespace", "/arm9", "--exclude",
                                 "joint_effort_cmd", "observer_state", "controller_state", "--rate", "2",
                                 "--wait", "30"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        qarm_ros.spin_until(lambda: replayer.poll() is not None, 120, "the replay to finish")
        # The controller answers the newest state (qarm_ros.qos.reader_qos latest): behind, it skips some
        # (bridged, or a restart past a 0.5 s gap on a very busy host); the last state is answered.
        qarm_ros.spin_until(lambda: 1_500_000_000 in cmds, 30, "the live controller's answer to the last state")
    finally:
        if replayer.poll() is None:
            replayer.kill()
    out, err = replayer.communicate()
    assert replayer.returncode == 0, err[-1500:]
    # Every recorded state republished (a lockstep state the controller was slow to answer goes out again,
    # and is recorded again, on a busy host), and no command.
    recorded = Bag(sorted(run.glob("*.mcap"))).counts()["/qarm/joint_states"]
    assert recorded >= 751 and f"/qarm/joint_states: {recorded}" in out and "joint_effort_cmd" not in out
    assert sub.get_publisher_count() == 1  # the only command publisher on /arm9 is the live controller
    # In order; a state the recording holds twice is answered twice, with the same stamp. The distinct states
    # answered and those bridged are at most the run's 751 (1.5 s at 500 Hz).
    assert cmds == sorted(cmds) and cmds[-1] == ctl.last_out.stamp_ns == 1_500_000_000
    assert ctl.samples + ctl.bridged <= recorded and len(set(cmds)) + ctl.bridged <= 751
