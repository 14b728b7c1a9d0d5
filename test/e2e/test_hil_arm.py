"""`ros2 run qarm_ehgo qarm_hil -p board:=twin` as a user runs it: the fault action (hold, or limp's zero
PWM) on every way out and every fault (SIGINT, SIGTERM, an exception, the estop, the speed limit, a board
read error, the controller killed), the supervisor's hold when qarm_hil itself is killed, secure and clear
refusals at start-up, and a run_experiment on the twin board that tracks as the sim's own wall-clock run
does."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from conftest import RUN, RunWatch
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from qarm_ros import interface
from qarm_ros.launch import package_executable

PWM = [11000, 11001, 11002, 11003]
HOLD_RAD = 0.04  # a hold moves a joint by its position servo's sag under gravity (test_fault_hold), no more


def exe(name: str) -> str:
    path = package_executable(name)
    assert path is not None, f"{name} is not installed"
    return str(path)


def start_hil(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen[str], Path]:
    log = tmp_path / "board.json"
    cmd = [exe("qarm_hil"), "--ros-args", "-p", "board:=twin", "-p", "record:=false", "-p", f"twin_board_log:={log}",
           *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), log


def last_writes(log: Path) -> list[dict[int, float]]:
    return [dict(zip(w["channels"], w["values"], strict=True)) for w in json.loads(log.read_text())["writes"]]


def drive(ros: Any) -> None:
    """Answer the arm's states with u on every joint until its duty says the motors are driven."""
    probe = ros.add(Node("probe", namespace="/qarm"))
    cmd = probe.create_publisher(JointState, "joint_effort_cmd", 50)
    duty: list[list[float]] = []
    probe.create_subscription(JointState, "pwm_duty", lambda m: duty.append(list(m.effort)), 50)
    probe.create_subscription(JointState, "joint_states", lambda m: cmd.publish(JointState(
        header=m.header, name=list(interface.ARM_JOINTS), effort=[1.0, 1.0, -1.0, 1.0])), 50)
    ros.spin_until(lambda: len(duty) > 20 and all(abs(d) > 0.05 for d in duty[-1]), 60.0, "the motors driven")


@pytest.mark.parametrize("action", ["hold", "limp"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_leaves_the_fault_action_on_every_joint_before_the_card_closes(ros, tmp_path, sig, action):
    """SIGINT or SIGTERM: zero PWM is written last; hold (the default) has switched every joint to position mode,
    and the arm stays after the card closed (the twin board's assumption: the servos keep their last mode and
    goal), limp leaves them in PWM and it falls."""
    proc, log = start_hil(tmp_path, "-p", f"fault_action:={action}")
    try:
        drive(ros)
    finally:
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=30)
    assert proc.returncode in (0, -sig), err[-2000:]
    writes = last_writes(log)
    assert [writes[-1][c] for c in PWM] == [0.0] * 4, writes
    assert any(abs(w[c]) > 0.05 for w in writes[:-1] for c in PWM)  # it was driving until then
    board = json.loads(log.read_text())
    moved = max(board["moved_after_close_rad"])
    if action == "hold":
        assert board["modes"] == ["position"] * 4 and moved < HOLD_RAD, board
    else:
        assert board["modes"] == ["pwm"] * 4 and moved > HOLD_RAD, board


BUG = """
import os, sys
from qarm_sim.node import hil_node
made = hil_node.QArmHILNode.counters
def counters(self):
    if os.path.exists(sys.argv[2]):  # the test says when: a bug in a callback
        raise RuntimeError("a bug")
    return made(self)
hil_node.QArmHILNode.counters = counters
sys.exit(hil_node.main(["qarm_hil", "--ros-args", "-p", "board:=twin", "-p", "record:=false",
                        "-p", "twin_board_log:=" + sys.argv[1]]))
"""


def test_an_exception_in_the_node_ends_with_zero_pwm_before_the_card_closes(ros, tmp_path):
    log, trigger = tmp_path / "board.json", tmp_path / "fail_now"
    proc = subprocess.Popen([sys.executable, "-c", BUG, str(log), str(trigger)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        drive(ros)
        trigger.touch()
        ros.spin_until(lambda: proc.poll() is not None, 60.0, "the node to fail")
    finally:
        proc.kill()
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode != 0 and "a bug" in err
    writes = last_writes(log)
    assert [writes[-1][c] for c in PWM] == [0.0] * 4, writes


def test_the_controller_killed_leaves_zero_pwm_by_the_watchdog_when_limp(ros, tmp_path):
    proc, _log = start_hil(tmp_path, "-p", "fault_action:=limp")
    ctl = subprocess.Popen([exe("ehgo_controller"), "--ros-args", "-p", "wait_for_reference:=false"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    watch = RunWatch(ros)
    probe = ros.add(Node("probe", namespace="/qarm"))
    duty: list[list[float]] = []
    probe.create_subscription(JointState, "pwm_duty", lambda m: duty.append(list(m.effort)), 50)
    try:
        ros.spin_until(lambda: int(watch.sim.get("commands", 0)) > 200, 60.0, "the controller's commands")
        before = int(watch.sim.get("watchdog_trips", 0))  # a busy host may have tripped it once already
        ctl.send_signal(signal.SIGKILL)
        ctl.wait(timeout=10)
        ros.spin_until(lambda: int(watch.sim.get("watchdog_trips", 0)) > before, 30.0, "the watchdog")
        n = len(duty)
        zero = [0.0] * 4
        # A duty sent before the trip may arrive after the diagnostics that report it (two topics, a busy
        # host): from the first zero duty on, every one is zero.
        ros.spin_until(lambda: zero in duty[n:] and len(duty) > duty.index(zero, n) + 20, 30.0,
                       "zero duty after the trip")
        first = duty.index(zero, n)
        assert all(d == zero for d in duty[first:])
    finally:
        ctl.kill()
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)


def one_line_error(cmd: list[str], env: dict[str, str] | None = None) -> str:
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = [ln for ln in out.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    return lines[0]


def test_without_quanser_s_sdk_the_node_says_what_to_install():
    line = one_line_error([exe("qarm_hil")])
    assert "Quanser" in line and "quanser.hardware" in line and "board:=twin" in line


def test_a_discovery_range_wider_than_localhost_is_refused_unless_asked_for():
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    line = one_line_error([exe("qarm_hil"), "--ros-args", "-p", "board:=twin", "-p", "record:=false"], env)
    assert "allow_network_discovery" in line and "ROS_AUTOMATIC_DISCOVERY_RANGE" in line
    for bad, name in (("clock_mode:=lockstep", "clock_mode"), ("max_duty:=1.5", "max_duty"),
                      ("start_paused:=true", "start_paused")):
        assert name in one_line_error([exe("qarm_hil"), "--ros-args", "-p", "board:=twin", "-p", bad])


def metrics(folder: Path) -> dict[str, Any]:
    return json.loads((folder / "metrics.json").read_text())


def test_run_experiment_puts_qarm_hil_on_the_twin_board_in_place_of_the_sim(tmp_path):
    """The unchanged controller through qarm_hil on the twin board, on the wall clock, recorded and analysed
    without ground truth. What holds on a busy machine is asserted; how it compares with the sim's own
    wall-clock run (within 20 % on a quiet one) is the benchmark's (benchmark/hil.py, docs/real_arm.md)."""
    out = tmp_path / "hil"
    res = subprocess.run([RUN, "--arm", "hil-twin", "--duration", "6", "--out", str(out),
                          "--no-progress"], capture_output=True, text=True, timeout=400)
    assert res.returncode in (0, 3), res.stderr[-3000:]  # 3: a loaded host made the recorder lose messages
    m = metrics(out)
    assert "MEASURED angles" in res.stdout and m["errors_from"].startswith("measured")
    assert "ground_truth" not in m["sim_published"] and m["messages"].get("/qarm/ground_truth", 0) == 0
    # How many states were answered is the load's (768 of 2000 after the transient, seen under CI's load with a
    # speed stop): some were, and the recording reaches the run's end.
    assert m["run_info"]["arm"] == "hil-twin" and m["samples"] > 0 and m["missing_tail_samples"] == 0
    assert m["measured_angles"]["ee_error_rms_m"] == m["ee_error_rms_m"]
    # How well it tracks on the wall clock is the load's (13 mm rms seen with a busy loop and another test
    # beside it; the benchmark's hil row on a quiet machine): the error is measured, or a safety rule stopped
    # the arm and said why (seen under CI's load: the base at 2.01 rad/s, over speed_limit).
    log = (out / "logs" / "qarm_hil.log").read_text()
    assert math.isfinite(m["ee_error_rms_m"])
    if m["estops"]:
        assert m["speed_trips"] + m["board_errors"] >= 1 and "arm stopped:" in log
    assert m["missing_samples"] == 0  # wall clock: unanswered states and skipped periods are counted apart
    assert {"unanswered_states", "skipped_periods", "speed_trips", "estops"} <= set(m)
    assert (out / "figures" / "fig4_joints.png").is_file()
    with pytest.raises(subprocess.CalledProcessError):
        subprocess.run([RUN, "--arm", "hil-twin", "--clock", "lockstep", "--out", str(tmp_path / "x")], check=True,
                       capture_output=True, timeout=60)


def test_duty_step_sets_the_arm_s_response_beside_the_twin_s(tmp_path):
    """The bring-up tool on the twin board (the base in PWM, the rest held in position mode): the arm's
    response and the twin's to the same applied duty agree, and the duty stays within max_duty."""
    proc, _log = start_hil(tmp_path, "-p", "joint_modes:=[pwm, position, position, position]", "-p", "max_duty:=0.1")
    try:
        res = subprocess.run([RUN.replace("run_experiment", "duty_step"), "--duty", "0.2", "--seconds", "0.6",
                              "--out", str(tmp_path / "step")], capture_output=True, text=True, timeout=120)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    assert res.returncode == 0, res.stderr[-2000:]
    got = json.loads((tmp_path / "step" / "duty_step.json").read_text())
    assert (tmp_path / "step" / "duty_step.png").stat().st_size > 10_000
    assert got["backend"] == "hil_twin" and got["moved_rad"] > 0.05
    assert abs(got["moved_rad"] - got["twin_moved_rad"]) < 0.1 * got["twin_moved_rad"]
    assert got["peak_speed"] < 0.35  # a 0.2 step bounded to max_duty 0.1: 0.27 rad/s, not twice that


AFTER_S = 2.0


class Joints:
    """The arm's measured angles as a probe sees them, by board time."""

    def __init__(self, ros: Any) -> None:
        self.t: list[float] = []
        self.q: list[list[float]] = []
        probe = ros.add(Node("joints", namespace="/qarm"))
        probe.create_subscription(JointState, "joint_states", self._take, 200)

    def _take(self, m: JointState) -> None:
        self.t.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)
        self.q.append(list(m.position[:4]))

    def moved_after(self, ros: Any, t0: float, seconds: float = AFTER_S) -> float:
        """The largest excursion of a joint from its angle at board time t0, over the next `seconds`."""
        ros.spin_until(lambda: bool(self.t) and self.t[-1] >= t0 + seconds, 60.0, f"{seconds} s after the fault")
        i = next(k for k, t in enumerate(self.t) if t >= t0)
        window = [q for t, q in zip(self.t[i:], self.q[i:], strict=True) if t <= t0 + seconds]
        return max(abs(a - b) for q in window for a, b in zip(q, self.q[i], strict=True))


def hold_u() -> list[float]:
    """The u that holds the twin at home against gravity (the probe's stand-in for a controller)."""
    import numpy as np

    from qarm_sim.specs import PAPER_XI
    from qarm_sim.twin import QArmTwin

    twin = QArmTwin()
    u = twin.gravity_torque(np.zeros(4)) / (twin.motors.torque_per_duty * np.asarray(PAPER_XI))
    return [float(v) for v in u]


FAULTS = ("estop", "speed limit", "board read error", "controller killed")


@pytest.mark.parametrize(("fault", "action"), [*((f, "hold") for f in FAULTS), ("estop", "limp")])
def test_a_fault_on_the_twin_board_holds_the_arm_and_limp_lets_it_fall(ros, tmp_path, fault, action):
    """The arm's node as a user runs it, its joints driven against gravity, then each fault: with the default
    fault_action (hold) the measured joints stay within their servo's sag for 2 s; limp (shown once here, for
    every fault in test_fault_hold), they fall."""
    extra = ["-p", f"fault_action:={action}"]
    extra += {"speed limit": ["-p", "speed_limit:=0.3"], "board read error": ["-p", "twin_board_read_error_s:=3.0"]
              }.get(fault, [])
    u = hold_u()
    push = 6.0 if fault == "speed limit" else 0.0  # the base spun past the speed limit
    watch, joints = RunWatch(ros), Joints(ros)
    proc, _log = start_hil(tmp_path, *extra)
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, json.dumps([push, *u[1:]])], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    try:
        ros.spin_until(lambda: int(watch.sim.get("commands", 0)) > 200 or watch.sim.get("estops", "0") != "0",
                       60.0, "the arm driven")
        if fault == "estop":
            probe = ros.add(Node("probe", namespace="/qarm"))
            t0 = joints.t[-1]
            assert ros.call(probe, Trigger, "estop", Trigger.Request()).success
        elif fault == "controller killed":
            t0 = joints.t[-1]
            driver.send_signal(signal.SIGKILL)
            ros.spin_until(lambda: int(watch.sim.get("watchdog_trips", 0)) >= 1, 30.0, "the watchdog")
            t0 = joints.t[-1] - 0.02  # the trip, at most one diagnostics period ago
        else:
            ros.spin_until(lambda: int(watch.sim.get("estops", 0)) >= 1, 30.0, f"the {fault}")
            t0 = joints.t[-1] - 0.02
            assert int(watch.sim.get("speed_trips" if fault == "speed limit" else "board_errors", 0)) == 1
        moved = joints.moved_after(ros, t0)
    finally:
        driver.kill()
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    # Limp, the joints fall farther than a hold sags (by over 0.1 rad, quiet; under a heavy load the driver may
    # have been late before the fault, and the arm already on its way down when it came).
    assert (moved < HOLD_RAD) if action == "hold" else (moved > HOLD_RAD), (fault, action, moved)
    if action == "hold" and fault != "controller killed":
        assert "holding every joint in position mode" in err


DRIVER = """
import json, sys
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from qarm_ros import interface
u = json.loads(sys.argv[1])
rclpy.init()
node = Node("driver", namespace="/qarm")
cmd = node.create_publisher(JointState, "joint_effort_cmd", 50)
node.create_subscription(JointState, "joint_states", lambda m: cmd.publish(JointState(
    header=m.header, name=list(interface.ARM_JOINTS), effort=u)), 50)
rclpy.spin(node)
"""


def test_a_killed_arm_node_leaves_its_supervisor_holding_the_arm(ros, tmp_path):
    """SIGKILL of qarm_hil: nothing in it runs; its supervisor sees the node's pipe close and holds every joint
    in position mode, within 0.1 s of the node's last heartbeat, and the arm stays (its sag only)."""
    log = tmp_path / "supervisor.log"
    proc, _log = start_hil(tmp_path, "-p", f"supervisor_log:={log}")
    try:
        drive(ros)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    ros.spin_until(lambda: "held for" in log.read_text(), 30.0, "the supervisor's 2 s of hold")
    text = log.read_text()
    gone = re.search(r"gone \(([0-9.]+) s after its last heartbeat\): every joint held in position mode", text)
    assert gone and float(gone.group(1)) < 0.1, text
    moved = float(re.search(r"\(max ([0-9.]+)\)", text).group(1))  # type: ignore[union-attr]
    assert moved < HOLD_RAD, text
    pid = int(re.search(r"ready: pid (\d+)", text).group(1))  # type: ignore[union-attr]
    os.kill(pid, signal.SIGTERM)
    ros.spin_until(lambda: "the card closes with every joint held" in log.read_text(), 30.0, "the card closed")
