"""The nodes driven by the real ROS 2 command line (ros2cli), as a user drives them by hand.

ros2cli is not on PyPI: these tests skip, saying so, where `ros2` is not installed. CI installs
it from the workplace's vendored sources when they exist (see .ci/run).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

ROS2 = shutil.which("ros2")
pytestmark = pytest.mark.skipif(ROS2 is None, reason="the ros2 command line (ros2cli) is not installed here")


def ros2(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(ROS2), *args], capture_output=True, text=True, timeout=timeout, env=os.environ)


@contextmanager
def sim(ns: str, *params: str) -> Iterator[subprocess.Popen[str]]:
    args = [str(ROS2), "run", "qarm_ehgo", "qarm_sim", "--ros-args", "-r", f"__ns:={ns}", "-p", "record:=false"]
    for p in params:
        args += ["-p", p]
    # Its own process group: `ros2 run` does not pass SIGINT on to the node it started.
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True,
                            start_new_session=True)
    try:
        yield proc
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.fixture(autouse=True, scope="module")
def no_daemon_left():
    """ros2cli starts a daemon for some verbs; this module's domain's daemon goes with it."""
    yield
    subprocess.run(["pkill", "-f", f"ros2-daemon --ros-domain-id {os.environ.get('ROS_DOMAIN_ID', '0')} "],
                   check=False)


def wait_for_service(name: str, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if name in ros2("service", "list", "--no-daemon", "--spin-time", "1").stdout.split():
            return
    raise AssertionError(f"{name} never appeared")


def echo_once(topic: str, field: str, timeout: float = 30.0) -> str:
    """One message's field, retried while discovery has not yet found the topic."""
    end = time.monotonic() + timeout
    while True:
        out = ros2("topic", "echo", "--once", "--field", field, topic, timeout=timeout)
        if out.returncode == 0 or time.monotonic() > end:
            assert out.returncode == 0, out.stderr
            return out.stdout


def test_ros2_run_and_topic_hz_show_the_sims_500_hz():
    """500 states per second of the sim's time (`--use-sim-time`: the sim's /clock). ros2 topic hz counts
    what its own process takes: on a busy 2-core host it fell behind and counted 318 per sim second (per
    wall second as little as 266), so the lower bound is what holds there; never more than 500."""
    with sim("/cli_hz"):
        out = subprocess.run(["timeout", "-s", "INT", "12", str(ROS2), "topic", "hz", "--use-sim-time",
                              "/cli_hz/joint_states"], capture_output=True, text=True, timeout=60)
    rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", out.stdout)]
    assert rates, out.stdout + out.stderr
    assert 200.0 < rates[-1] < 505.0, out.stdout[-500:]


def param(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """`ros2 param ARGS` without the daemon, again while its node has not yet discovered the target
    ("Node not found": discovery within --spin-time is a race on a busy machine)."""
    end = time.monotonic() + timeout
    while True:
        out = ros2("param", *args[:1], "--no-daemon", "--spin-time", "2", *args[1:])
        if "Node not found" not in out.stdout + out.stderr or time.monotonic() > end:
            return out


def test_ros2_param_set_is_accepted_or_refused_with_the_parameters_name():
    with sim("/cli_param"):
        wait_for_service("/cli_param/qarm_sim/set_parameters")
        node = "/cli_param/qarm_sim"
        ok = param("set", node, "command_timeout_s", "0.2")
        assert "Set parameter successful" in ok.stdout, ok.stdout + ok.stderr
        assert "0.2" in param("get", node, "command_timeout_s").stdout
        bad = param("set", node, "command_timeout_s", "-1.0")
        assert "command_timeout_s must be > 0" in bad.stdout + bad.stderr
        fixed = param("set", node, "clock_mode", "lockstep")
        assert "clock_mode" in fixed.stdout + fixed.stderr and "successful" not in fixed.stdout


def test_ros2_service_call_reset_puts_the_arm_back_at_time_zero():
    with sim("/cli_srv", "clock_mode:=wall", "reset_pose:=[0.1, 0.0, 0.0, 0.0]"):
        wait_for_service("/cli_srv/reset")
        out = ros2("service", "call", "/cli_srv/reset", "std_srvs/srv/Trigger")
        assert "success=True" in out.stdout, out.stdout + out.stderr
        assert "reset to [0.1, 0.0, 0.0, 0.0]" in out.stdout


def test_one_position_command_from_ros2_topic_pub_moves_the_arm_and_holds_it():
    with sim("/cli_pos", "joint_modes:=[position, position, position, position]"):
        wait_for_service("/cli_pos/reset")
        # One message, its writer kept 5 s after it (default 0.1 s): the match is seen from the publisher's
        # side first; on a busy machine the sim's side matched only after a 0.1 s writer had gone.
        out = ros2("topic", "pub", "--once", "-w", "1", "--keep-alive", "5", "/cli_pos/joint_position_cmd",
                   "std_msgs/msg/Float64MultiArray", "{data: [0.4, 0.0, 0.0, 0.0]}")
        assert out.returncode == 0, out.stderr
        end = time.monotonic() + 30
        base = 0.0
        while time.monotonic() < end:  # the base has no gravity: it goes all the way, and stays
            text = echo_once("/cli_pos/joint_states", "position")
            values = re.search(r"\[([^\]]*)\]", text)  # printed as array('d', [...]), maybe after QoS notices
            assert values is not None, text
            base = float(values.group(1).split(",")[0])
            if abs(base - 0.4) < 0.005:
                break
        assert abs(base - 0.4) < 0.005
        diag = echo_once("/cli_pos/diagnostics", "status")
        assert "key='watchdog_trips'\n  value='0'" in diag or "watchdog_trips', value='0'" in diag
