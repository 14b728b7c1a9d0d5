"""What a ROS user meets running the nodes by hand: position mode like Quanser's driver, lockstep
with the one documented setting, a clean start in any order, one stamp rule, two arms, the shell."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from conftest import REPO
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import DescribeParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from ehgo_control.analysis.measure import measure
from ehgo_control.analysis.run import load
from ehgo_control.control.gains import changed_joints
from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.controller_params import default_gain_params
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from ehgo_control.testing.harness import Samples, params
from qarm_ros.launch import package_executable
from qarm_ros.stamps import set_stamp
from qarm_sim import kinematics
from qarm_sim.node.sim_node import QArmSimNode
from qarm_sim.specs import ARM_JOINTS


def test_sourcing_setup_env_leaves_the_shell_as_it_was():
    script = ("source scripts/setup_env >/dev/null 2>&1; false; echo ${UNSET_VARIABLE_X:-}; echo alive; "
              "set -o | grep -E '^(errexit|nounset|pipefail) '")
    out = subprocess.run(["bash", "-c", script], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert "alive" in out.stdout
    assert all(line.split()[-1] == "off" for line in out.stdout.splitlines()[-3:]), out.stdout


def test_position_mode_holds_from_the_start_and_one_message_moves_the_arm_for_good(ros):
    start = [0.0, 0.1, -0.1, 0.0]
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                    real_time_factor=4.0, joint_modes=["position"] * 4, initial_pose=start)))
    probe = ros.add(Samples())
    ros.spin_until(lambda: sim.twin.time >= 1.0, 30, "1 s of sim time")
    # Holds the start pose (within the P-only servo's sag under gravity), not falling onto its stops.
    assert np.abs(sim.twin.q - start).max() < 0.03
    pub = probe.create_publisher(Float64MultiArray, "joint_position_cmd", 10)
    ros.wait_matched(pub, 1)
    goal = [0.3, 0.2, -0.2, 0.1]
    pub.publish(Float64MultiArray(data=goal))  # once, as `ros2 topic pub --once` does
    ros.spin_until(lambda: sim.loop.counters.commands == 1, 10, "the command")
    t0 = sim.twin.time
    ros.spin_until(lambda: sim.twin.time >= t0 + 3.0, 60, "3 s more")
    there = sim.twin.q
    assert abs(there[0] - goal[0]) < 0.005 and np.abs(there - goal).max() < 0.05  # gravity-free base: exact
    ros.spin_until(lambda: sim.twin.time >= t0 + 4.0, 60, "1 s more")
    assert np.abs(sim.twin.q - there).max() < 5e-3  # and stays there (the last mrad of settling aside)
    assert sim.loop.counters.watchdog_trips == 0 and sim.twin.torque_enabled


def _tool_error_after(samples: Samples, t_from: float) -> float:
    truth, ref = samples.series["ground_truth"], samples.series["reference"]
    stamps = [s for s in sorted(set(truth) & set(ref)) if s >= t_from * 1e9]
    assert len(stamps) > 100
    return max(float(np.linalg.norm(kinematics.forward(np.array(truth[s].points[0].positions))
                                    - kinematics.forward(np.array(ref[s].points[0].positions)))) for s in stamps)


@pytest.mark.parametrize("last", ["trajectory", "controller"])
def test_lockstep_by_hand_needs_only_the_sims_clock_mode_and_any_start_order(ros, last):
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="lockstep",
                                    max_sim_time=4.0)))
    probe = ros.add(Samples())
    first = (lambda: EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller")),  # nothing else set
             lambda: TrajectoryNode(params("trajectory.yaml", "trajectory")))
    early = ros.add((first[0] if last == "trajectory" else first[1])())
    ros.wait_matched(sim.outbox.pubs["joint_states"], 2)
    # The late node is missing: the sim republishes its unanswered state at t = 0; time stands still.
    ros.spin_until(lambda: sum(1 for s, _ in probe.arrived["joint_states"] if s == 0) >= 2, 20, "the state republished")
    assert sim.twin.time_ns == 0 and sim.loop.counters.commands == 0
    # A controller that comes last missed the trajectory's first window: the republished state brings it again.
    late = ros.add((first[1] if last == "trajectory" else first[0])())
    ctl = early if last == "trajectory" else late
    ros.spin_until(lambda: ctl.gate.clock_mode == "lockstep", 20, "the controller to learn the clock")
    ros.spin_until(lambda: sim.twin.time >= 4.0 - 1e-9, 120, "the end")
    assert not ctl.gate.stale_reference
    assert _tool_error_after(probe, 2.0) < 0.003


def test_a_controller_started_before_the_trajectory_waits_and_stays_ok(ros):
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                    real_time_factor=2.0)))
    ctl = ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller")))
    probe = ros.add(Samples())
    ros.spin_until(lambda: ctl.gate.samples_before_first_reference > 50, 30, "samples before a reference")
    ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory")))
    ros.spin_until(lambda: not ctl.gate.refs.empty, 30, "the first reference")
    t0 = sim.twin.time
    ros.spin_until(lambda: sim.twin.time > t0 + 1.0, 60, "1 s of tracking")
    assert ctl.problems.counts.total() == 0, ctl.problems.counts
    status = [s for s in probe.controller_status if float(s["sim_time"]) > t0]
    assert status and all(int(s["samples_before_first_reference"]) > 50 for s in status)
    levels: list[int] = []
    probe.create_subscription(DiagnosticArray, "controller_status",
                              lambda m: levels.extend(int.from_bytes(st.level, "little") for st in m.status), 10)
    ros.spin_until(lambda: len(levels) >= 3, 30, "statuses")
    assert set(levels) == {0}  # OK: waiting for the first reference is not an error


def test_one_stamp_rule_stale_and_future_commands_are_refused_in_both_clocks(ros):
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                     real_time_factor=4.0)))
    pub = ros.add(Node("commander", namespace="qarm")).create_publisher(JointState, "joint_effort_cmd", 10)
    ros.wait_matched(pub, 1)
    ros.spin_until(lambda: sim.twin.time > 0.5, 30, "0.5 s of sim time")
    counts = sim.problems.counts
    pub.publish(JointState(name=list(ARM_JOINTS), effort=[0.0] * 4))  # stamped 0, 0.5 s ago
    ros.spin_until(lambda: counts["stale_command"] == 1, 10, "the stale count")
    future = JointState(name=list(ARM_JOINTS), effort=[0.0] * 4)
    set_stamp(future.header.stamp, sim.twin.time_ns + 10_000_000_000)
    pub.publish(future)
    ros.spin_until(lambda: counts["future_command"] == 1, 10, "the future count")
    late = JointState(name=list(ARM_JOINTS), effort=[0.0] * 4)
    set_stamp(late.header.stamp, sim.twin.time_ns - 2 * 2_000_000)  # two periods late: applied, as on hardware
    pub.publish(late)
    ros.spin_until(lambda: sim.loop.counters.commands == 1, 10, "the late command applied")
    assert sim.loop.counters.commands == 1 and counts["stale_command"] == 1


def test_two_arms_in_one_domain_track_with_one_clock(ros):
    sims, probes = [], []
    for ns, clock in (("qarm", True), ("arm2", False)):
        sims.append(ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="lockstep",
                                              max_sim_time=3.0, publish_clock=clock), namespace=ns)))
        ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller"), namespace=ns))
        ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory"), namespace=ns))
        probes.append(ros.add(Samples(ns)))
    ros.spin_until(lambda: all(s.twin.time >= 3.0 - 1e-9 for s in sims), 180, "both arms at the end")
    assert probes[0].count_publishers("/clock") == 1
    assert sims[1].outbox.counts.get("/clock", 0) == 0
    assert sims[0].outbox.counts["/clock"] == sims[0].outbox.counts["joint_states"]
    for probe in probes:
        assert _tool_error_after(probe, 2.0) < 0.003


def test_small_ones_hurwitz_names_what_was_set_mode_is_read_only_services_are_logged(ros):
    values = {k: v for k, (v, _d) in default_gain_params().items()}
    values["arm_joint.gamma3"] = 100.0
    with pytest.raises(ValueError, match=r"arm_joint\.gamma3: .* is not Hurwitz"):
        changed_joints(values, ["arm_joint.gamma3"])
    values["arm_joint.gamma3"], values["arm_joint.gamma1"] = 1.0, 0.2
    with pytest.raises(ValueError, match=r"arm_joint\.gamma1: .* is not Hurwitz"):
        changed_joints(values, ["arm_joint.gamma1"])

    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="lockstep")))
    ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller")))
    probe = ros.add(Samples())
    logs: list[str] = []
    probe.create_subscription(Log, "/rosout", lambda m: logs.append(m.msg), 100)
    describe = probe.create_client(DescribeParameters, "ehgo_controller/describe_parameters")
    assert describe.wait_for_service(timeout_sec=10)
    fut = describe.call_async(DescribeParameters.Request(names=["mode", "base_joint.alpha1"]))
    ros.spin_until(fut.done, 10, "describe_parameters")
    assert [d.read_only for d in fut.result().descriptors] == [True, False]
    reset = probe.create_client(Trigger, "reset")
    assert reset.wait_for_service(timeout_sec=10)
    fut = reset.call_async(Trigger.Request())
    ros.spin_until(fut.done, 10, "reset")
    ros.spin_until(lambda: any("reset service" in m for m in logs), 10, "the reset in the log")
    assert sim.twin.time_ns == 0


def test_analysis_keeps_the_last_segment_after_a_reset_and_lists_parameter_changes(ros, tmp_path):
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=True, record_dir=str(tmp_path / "bag"),
                                    clock_mode="lockstep", max_sim_time=1.5)))
    ctl = ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller")))
    ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory")))
    try:
        ros.spin_until(lambda: sim.twin.time >= 0.8, 120, "0.8 s")
        assert ctl.set_parameters([Parameter("base_joint.alpha1", value=25.0)])[0].successful
        ros.spin_until(lambda: sim.twin.time >= 1.5 - 1e-9, 120, "the end of the first segment")
        # A shorter second segment: overlaid on the first, samples after 1.0 s would remain.
        assert sim.set_parameters([Parameter("max_sim_time", value=1.0)])[0].successful
        res = Trigger.Response()
        sim.arm_services.reset(Trigger.Request(), res)
        assert res.success and sim.twin.time_ns == 0
        ros.spin_until(lambda: sim.twin.time >= 1.0 - 1e-9, 120, "the end of the second segment")
        recorded: dict[str, str] = {}
        probe = ros.add(Samples())
        probe.create_subscription(DiagnosticArray, "recorder_status", lambda m: recorded.update(
            {kv.key: kv.value for st in m.status for kv in st.values}), 10)
        ros.spin_until(lambda: recorded.get("/qarm/ground_truth") == str(sim.outbox.counts["ground_truth"]),
                   30, "the recorder to hold every ground_truth")
    finally:
        sim.close()
    loaded = load(tmp_path / "bag")
    run = loaded.data
    assert run.segments == 2
    assert run.t[0] == 0.0 and np.all(np.diff(run.t) > 0) and run.t[-1] <= 1.0 + 1e-9
    assert len(run.t) > 450  # the second segment's 500 samples, not the two overlaid
    change = [c for c in run.parameter_changes if c["name"] == "base_joint.alpha1"]
    assert change and change[0]["value"] == 25.0 and 0.7 <= change[0]["sim_time"] <= 1.0
    assert change[0]["segment"] == 1
    m = measure(loaded).values
    assert m["segments"] == 2 and "the last of 2" in m["analysed_segment"]
    assert m["gains"] == "tuned"  # read from the recorded parameters, not "unknown"



def _sim_exe() -> str:
    exe = package_executable("qarm_sim")
    assert exe is not None
    return str(exe)


def test_realtime_priority_runs_the_loop_thread_fifo_or_is_refused_by_name():
    import os
    import shutil
    import signal

    bad = subprocess.run([_sim_exe(), "--ros-args", "-p", "record:=false", "-p", "realtime_priority:=150"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "realtime_priority must be 0 (off) or within 1..99" in bad.stderr
    if os.geteuid() != 0 or not (shutil.which("setpriv") and shutil.which("prlimit")):
        pytest.skip("needs root, setpriv and prlimit to show both the grant and the refusal")
    refused = subprocess.run(["prlimit", "--rtprio=0", "setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice",
                              _sim_exe(), "--ros-args", "-p", "record:=false", "-p", "realtime_priority:=10"],
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2
    assert refused.stderr.strip().splitlines()[-1].startswith("qarm_sim: error: realtime_priority 10: the OS refused")
    proc = subprocess.Popen([_sim_exe(), "--ros-args", "-r", "__ns:=/rt", "-p", "record:=false",
                             "-p", "realtime_priority:=10"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:  # the node says it is up once its constructor (and the scheduling) is done
            if "QArm twin up" in line:
                break
        assert os.sched_getscheduler(proc.pid) == os.SCHED_FIFO  # the main thread, which spins the loop
        assert os.sched_getparam(proc.pid).sched_priority == 10
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
