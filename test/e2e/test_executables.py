"""`ros2 run qarm_ehgo <exe>` resolution, --help, namespaces, and user errors at start-up."""

from __future__ import annotations

import os
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest
from conftest import REPO

EXES = ["qarm_sim", "qarm_hil", "ehgo_controller", "trajectory", "recorder", "closed_loop", "foxglove_live"]


def resolve(exe: str) -> Path:
    """What ros2run does: the package's ament index prefix, then <prefix>/lib/<pkg>/<exe>."""
    for prefix in os.environ["AMENT_PREFIX_PATH"].split(os.pathsep):
        marker = Path(prefix) / "share/ament_index/resource_index/packages/qarm_ehgo"
        if marker.is_file():
            path = Path(prefix) / "lib" / "qarm_ehgo" / exe
            assert path.is_file(), f"{path} missing"
            assert os.access(path, os.X_OK), f"{path} is not executable"
            return path
    raise AssertionError("qarm_ehgo is not in the ament index on AMENT_PREFIX_PATH")


def run(args, timeout=30, env=None):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.parametrize("exe", EXES)
def test_each_executable_resolves_and_prints_help(exe):
    out = run([str(resolve(exe)), "--help"])
    assert out.returncode == 0, out.stderr
    assert f"usage: ros2 run qarm_ehgo {exe}" in out.stdout
    assert "Parameters" in out.stdout


def test_help_works_without_an_activated_venv():
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/root")}
    out = run([str(resolve("qarm_sim")), "--help"], env=env)
    assert out.returncode == 0, out.stderr


def one_line_error(out, *needles):
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    assert "Traceback" not in out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1, out.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def test_missing_params_file_is_one_line(tmp_path):
    missing = tmp_path / "nope.yaml"
    one_line_error(run([str(resolve("qarm_sim")), "--ros-args", "--params-file", str(missing)]), str(missing))


def test_malformed_params_file_is_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/qarm_sim:\n  ros__parameters: [\n")
    one_line_error(run([str(resolve("ehgo_controller")), "--ros-args", "--params-file", str(bad)]),
                   str(bad), "not valid YAML")


def test_unknown_parameter_is_named():
    out = run([str(resolve("ehgo_controller")), "--ros-args", "-p", "bogus_gain:=1.0"])
    one_line_error(out, "bogus_gain")


def test_bad_gain_is_named():
    out = run([str(resolve("ehgo_controller")), "--ros-args", "-p", "base_joint.epsilon:=-0.1"])
    one_line_error(out, "base_joint.epsilon")


def test_physics_rate_that_does_not_divide_is_refused():
    out = run([str(resolve("qarm_sim")), "--ros-args", "-p", "physics_rate_hz:=1250.0", "-p", "record:=false"])
    one_line_error(out, "physics_rate_hz", "integer multiple")


def test_trajectory_outside_the_workspace_is_refused():
    out = run([str(resolve("trajectory")), "--ros-args", "-p", "circle_center_x:=0.9"])
    one_line_error(out, "circle")


@contextmanager
def listening(topic: str, count: int, timeout: float):
    """A probe node on `topic` (JointState): yields its node and the messages it got, at least
    `count` unless `timeout` ran out first."""
    import time

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = Node("exe_probe")
    got: list[JointState] = []
    node.create_subscription(JointState, topic, got.append, 100)
    try:
        end = time.monotonic() + timeout
        while len(got) < count and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        yield node, got
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_namespace_remap_runs_a_second_arm():
    proc = subprocess.Popen([str(resolve("qarm_sim")), "--ros-args", "-r", "__ns:=/arm2", "-p", "record:=false",
                             "-p", "clock_mode:=wall"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with listening("/arm2/joint_states", 1, 30) as (node, got):
            assert got, "no joint_states on /arm2/joint_states"
            assert got[0].name[:4] == ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"]
            assert node.count_publishers("/qarm/joint_states") == 0
    finally:
        proc.send_signal(2)
        proc.wait(timeout=20)
    assert proc.returncode == 0


def test_closed_loop_runs_the_three_nodes_in_one_process_and_stops_cleanly(tmp_path):
    config = REPO / "config"
    files = [config / "qarm_sim.yaml", config / "ehgo_tuned.yaml", config / "trajectory.yaml"]
    extra = tmp_path / "sim.yaml"
    # lockstep: a wall-clock loop at 500 Hz starves on a machine with no core to spare (seen with five
    # CPU-bound processes on 2 cores: watchdog trips, 14 commands in 60 s); this test is about the composition
    extra.write_text(f"/**/qarm_sim:\n  ros__parameters:\n    record_dir: {tmp_path / 'bag'}\n"
                     "    clock_mode: lockstep\n")
    args = [str(resolve("closed_loop")), "--ros-args", "-r", "__ns:=/arm3"]
    for f in [*files, extra]:
        args += ["--params-file", str(f)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with listening("/arm3/joint_effort_cmd", 50, 60) as (_node, cmds):
            assert len(cmds) >= 50, "the composed controller never answered"
            assert cmds[-1].name == ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"]
    finally:
        proc.send_signal(2)
        _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "error" not in err.lower(), err
    assert list((tmp_path / "bag").glob("*.mcap")), "the composed run was not recorded"


def test_closed_loop_refuses_a_parameter_no_node_declares():
    out = run([str(resolve("closed_loop")), "--ros-args", "-p", "bogus:=1"])
    one_line_error(out, "bogus")
