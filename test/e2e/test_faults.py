"""Faults, each bounded: a stalled or killed recorder, a killed controller, sim or trajectory.

Stalls and kills are injected with signals at known points of a run (the fault itself is the
only thing timed); everything else waits on events: files, counters, the graph.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import RUN


def _recorder_pid(folder: Path, timeout: float = 60.0) -> int:
    """The recorder writing into `folder` (its command line names it)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                cmd = (proc / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"ehgo_control.recording.recorder_node" in cmd and f"output_dir:={folder}".encode() in cmd:
                return int(proc.name)
        time.sleep(0.05)
    raise AssertionError(f"no recorder for {folder}")


def _wait_sim_time(folder: Path, proc: subprocess.Popen, t: float, timeout: float = 120.0) -> None:
    """Until the bag holds a message past sim time t (the recorder's own chunks grow the file)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        bag = next(folder.glob("*.mcap"), None)
        if bag is not None and bag.stat().st_size > 200_000 * t:
            return
        time.sleep(0.05)
    raise AssertionError("the run did not get going")


def _stalled_run(tmp_path: Path, backpressure: bool, stalls: int = 1, stall_s: float = 2.0,
                 duration_s: float = 5.0) -> tuple[subprocess.CompletedProcess[str], dict]:
    scen = tmp_path / "stall.yaml"
    scen.write_text(yaml.safe_dump({"description": "nominal, recorder stalled", "duration_s": duration_s,
                                    "sim": {"record_backpressure": backpressure}}))
    out = tmp_path / "run"
    proc = subprocess.Popen([RUN, "--scenario", str(scen), "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pid = _recorder_pid(out)
    _wait_sim_time(out, proc, 1.0)
    for _ in range(stalls):  # a page-fault storm or a slow disk
        os.kill(pid, signal.SIGSTOP)
        time.sleep(stall_s)
        os.kill(pid, signal.SIGCONT)
        time.sleep(0.5)
    stdout, stderr = proc.communicate(timeout=300)
    res = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    return res, json.loads((out / "metrics.json").read_text())


def test_a_stalled_recorder_slows_lockstep_and_loses_nothing(tmp_path):
    """Six stalls of 1 s: the controller's answers too come back from its history after each
    (with a history of 100 instead of answer_qos's 1000, 2 of 3 such runs missed 12 and 15)."""
    res, m = _stalled_run(tmp_path, backpressure=True, stalls=6, stall_s=1.0, duration_s=12.0)
    assert res.returncode == 0, res.stderr[-2000:]
    assert m["recording_complete"] and m["lost_messages"] == {} and m["missing_samples"] == 0
    assert m["messages"]["/qarm/joint_states"] >= m["sim_published"]["joint_states"] >= 6000
    n = m["messages"]["/qarm/joint_states"]
    for topic in ("joint_effort_cmd", "controller_state", "observer_state"):
        assert m["messages"][f"/qarm/{topic}"] == n, topic
    assert "PASS" in res.stdout or "claims" in res.stdout


def test_without_backpressure_the_loss_is_loud(tmp_path):
    """What lockstep did before: the same stall loses messages; the run says so and fails."""
    res, m = _stalled_run(tmp_path, backpressure=False)
    assert res.returncode == 3
    assert not m["recording_complete"] and m["lost_messages"].get("joint_states", 0) > 0
    assert "the recording is incomplete" in res.stderr and "INCOMPLETE" in res.stdout
    assert "PASS" not in res.stdout


def test_a_killed_recorder_leaves_an_incomplete_run_with_its_metadata(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([RUN, "--duration", "6", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pid = _recorder_pid(out)
    _wait_sim_time(out, proc, 1.5)
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 3, stderr[-2000:]
    assert "PASS" not in stdout and "INCOMPLETE" in stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["recovered"] and not m["recording_complete"]
    assert m["scenario"] == "disturbance" and m["gains"] == "tuned"  # written at the start, kept
    assert m["duration_s"] > 0.5
    assert (out / "recovered").is_dir()


@pytest.mark.parametrize("bad", [{"record_backpressure": "yes"}])
def test_the_backpressure_switch_is_a_boolean(tmp_path, bad):
    scen = tmp_path / "bad.yaml"
    scen.write_text(yaml.safe_dump({"sim": bad, "duration_s": 1.0}))
    res = subprocess.run([RUN, "--scenario", str(scen), "--out", str(tmp_path / "run"), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode != 0


# -- nodes that die, in one executor: the dead node is removed and destroyed, as SIGKILL leaves it --


def _loop(ros, clock="wall"):
    from ehgo_control.nodes.trajectory_node import TrajectoryNode
    from ehgo_control.testing.harness import Samples, as_parameters, config_values, controller_node
    from qarm_sim.node.sim_node import QArmSimNode

    samples = ros.add(Samples())
    sim = ros.add(QArmSimNode(as_parameters(config_values("qarm_sim.yaml", "qarm_sim", record=False,
                                                          clock_mode=clock))))
    ctl = ros.add(controller_node("ehgo", "tuned", {}))
    traj = ros.add(TrajectoryNode(as_parameters(config_values("trajectory.yaml", "trajectory"))))
    ros.wait_matched(sim.pub_js, 3)
    return samples, sim, ctl, traj


def _kill(ros, node):
    ros.executor.remove_node(node)
    ros.nodes.remove(node)
    node.destroy_node()


def _tool_error(samples, after_ns):
    from qarm_sim import kinematics

    truth, ref = samples.series["ground_truth"], samples.series["reference"]
    errs = [float(np.linalg.norm(kinematics.forward(np.array(truth[s].points[0].positions))
                                 - kinematics.forward(np.array(ref[s].points[0].positions))))
            for s in sorted(truth) if s >= after_ns and s in ref]
    return max(errs), len(errs)


def test_a_killed_controller_trips_the_watchdog_once_and_a_new_one_resumes_tracking(qarm_ros):
    from ehgo_control.testing.harness import controller_node

    samples, sim, ctl, _traj = _loop(qarm_ros)
    qarm_ros.spin_until(lambda: sim.twin.time >= 3.0, 60, "3 s of tracking")
    _kill(qarm_ros, ctl)
    qarm_ros.spin_until(lambda: sim.counters["watchdog_trips"] >= 1, 30, "the watchdog")
    killed_at, killed_at_ns = sim.twin.time, sim.twin.time_ns
    qarm_ros.spin_until(lambda: sim.twin.time >= killed_at + 0.5, 30, "half a second without a controller")
    assert sim.counters["watchdog_trips"] == 1 and not sim.twin.torque_enabled
    assert sim.commands.torque_off_reported  # said, once (the flag keeps it from being said again)
    off = sim.counters["torque_off_steps"]
    assert 250 <= off <= sim.counters["steps"] - 1500  # half a second at least, none of the 3 s before
    qarm_ros.add(controller_node("ehgo", "tuned", {}))
    first = [None]

    def commanded() -> bool:
        cmds = [s for s in samples.series.get("joint_effort_cmd", {}) if s > sim.twin.time_ns - 10**8]
        if cmds and first[0] is None:
            first[0] = min(cmds)
        return first[0] is not None

    qarm_ros.spin_until(commanded, 30, "the new controller's first command")
    qarm_ros.spin_until(lambda: sim.twin.time_ns >= first[0] + 4 * 10**9, 60, "4 s of the new controller")
    err, n = _tool_error(samples, first[0] + 3 * 10**9)
    assert n > 100 and err < 0.005
    assert sim.counters["watchdog_trips"] == 1
    back_on = (first[0] - killed_at_ns) // 2_000_000  # steps from the trip to the new controller's first command
    assert sim.counters["torque_off_steps"] <= back_on + 2  # counting stopped when the torque came back


def test_a_killed_sim_is_noticed_once_and_a_new_sim_is_followed(qarm_ros):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.node import Node

    from ehgo_control.testing.harness import as_parameters, config_values
    from qarm_sim.node.sim_node import QArmSimNode

    _samples, sim, ctl, _traj = _loop(qarm_ros)
    levels = []
    watcher = qarm_ros.add(Node("status_watcher", namespace="qarm"))
    watcher.create_subscription(DiagnosticArray, "controller_status",
                                lambda m: levels.extend(st.level for st in m.status), 100)
    qarm_ros.spin_until(lambda: sim.twin.time >= 1.0, 60, "1 s of the loop")
    _kill(qarm_ros, sim)
    qarm_ros.spin_until(lambda: DiagnosticStatus.ERROR in levels, 30, "the controller to say ERROR")
    t = time.monotonic()
    qarm_ros.spin_until(lambda: time.monotonic() > t + 1.0, 5, "a second more of silence")
    said = [b for b in levels if b in (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)]
    assert said == [DiagnosticStatus.WARN, DiagnosticStatus.ERROR]  # each once
    samples_before = ctl.samples
    new = qarm_ros.add(QArmSimNode(as_parameters(config_values("qarm_sim.yaml", "qarm_sim", record=False,
                                                               clock_mode="wall"))))
    qarm_ros.spin_until(lambda: new.twin.time >= 2.0, 60, "the new sim to run 2 s")
    assert ctl.silence == 0 and ctl.samples > samples_before + 500
    assert new.counters["commands"] > 500


def test_a_killed_trajectory_leaves_the_controller_holding_its_last_point(qarm_ros):
    from ehgo_control.control.types import Reference

    samples, sim, ctl, traj = _loop(qarm_ros, clock="wall")
    qarm_ros.spin_until(lambda: sim.twin.time >= 3.0, 60, "3 s of the loop")
    _kill(qarm_ros, traj)
    qarm_ros.spin_until(lambda: ctl.stale_reference, 30, "the controller to notice")
    held = ctl.refs.latest()
    assert isinstance(held, Reference) and not held.velocity.any() and not held.acceleration.any()
    t = sim.twin.time
    qarm_ros.spin_until(lambda: sim.twin.time >= t + 2.0, 60, "2 s of holding")
    truth = samples.series["ground_truth"]
    last = truth[max(truth)].points[0].positions
    np.testing.assert_allclose(last[:3], held.position[:3], atol=0.01)  # it went to the held point and stays
    assert sim.counters["watchdog_trips"] == 0
