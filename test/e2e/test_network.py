"""A real link between the sim and the controller: two network namespaces joined by a veth pair.

Needs root and `ip netns`; delay needs the kernel's sch_netem. Each test makes and removes its
own namespaces, links and rules, and skips with the reason where the machine lacks them.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import pytest

from ehgo_control.experiment.run import network

# One worker takes them all (pytest-xdist's loadgroup): they make and count network namespaces.
pytestmark = pytest.mark.xdist_group("netns")


def _need(**kw):
    reason = network.missing_tools(**kw)
    if reason:
        pytest.skip(reason)


def _torque_back_after_every_trip(folder: Path, trips: int) -> None:
    log = (folder / "qarm_sim.log").read_text()
    assert log.count("torque off") == trips and log.count("valid commands again: torque on") == trips


def test_the_loop_runs_across_the_link_and_the_namespaces_are_removed(tmp_path):
    """What holds on any machine, however busy: the loop runs to its end across the link, and a trip
    of the watchdog (the controller starved for 0.1 s on a loaded machine) ends with the torque on
    again. How well it tracks, and whether the niced recorder keeps up on the wall clock, are
    figures that load changes (with a CPU-bound process beside it here, 2 cores: 212 mm in the last
    2 s, 46 of 2501 states lost to the recorder, said as such): docs/network.md gives a quiet
    machine's."""
    _need()
    before = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    row = network.run(network.Setting(), tmp_path / "link", duration=5.0)
    _torque_back_after_every_trip(tmp_path / "link", row["watchdog_trips"])
    assert row["published_joint_states"] == 2501  # the run's 5 s at 500 Hz, to its end
    after = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert after == before


def _bridged_states(folder: Path) -> int:
    """The most states the controller said it bridged (controller_status; its last message can be a
    silence report without the count, once the arm has stopped)."""
    from rosbags.highlevel import AnyReader

    from ehgo_control.recording.fast_read import STORE

    most = -1
    with AnyReader([folder], default_typestore=STORE) as reader:
        con = [c for c in reader.connections if c.topic == "/qarm/controller_status"]
        for c, _t, raw in reader.messages(connections=con):
            msg: Any = reader.deserialize(raw, c.msgtype)
            for st in msg.status:
                values = {kv.key: kv.value for kv in st.values}
                if "bridged_states" in values:
                    most = max(most, int(values["bridged_states"]))
    assert most >= 0, "no controller_status with bridged_states"
    return most


@pytest.mark.parametrize("loss_pct", [1.0, 5.0])
def test_a_lossy_link_with_the_sensor_data_choice_holds_the_loop(tmp_path, loss_pct):
    """1 % and 5 % of the packets lost each way, the loop's streams BEST_EFFORT: a lost state or command is
    one period on the last command (a late command), the observer bridges the states it never got,
    and nothing waits for repairs. With RELIABLE streams the same link held 90 % of the periods late
    and tripped the watchdog 13 times (docs/network.md, a quiet machine's figures: 8 % late, no trip with
    sensor_data). What is asserted holds on a busy machine too (where the late share reached 70 %):
    the loop runs to its end, losses are seen and bridged, every trip of the watchdog is ended."""
    _need(loss=True)
    row = network.run(network.Setting(loss_pct=loss_pct), tmp_path / "loss", duration=5.0)
    assert row["published_joint_states"] == 2501
    assert row["unanswered_states"] > 0
    _torque_back_after_every_trip(tmp_path / "loss", row["watchdog_trips"])
    assert _bridged_states(tmp_path / "loss") > 0


def test_an_outage_ends_in_a_torque_off_and_the_torque_on_again(tmp_path):
    """The torque goes off 0.1 s into the outage and stays off through it: the sim keeps its clock
    while no datagram gets through (a blocking send had froze it there, watchdog and all); once the
    link is back the commands come again and the torque is on. The states DDS resends then are
    answered late: on a busy machine the controller can fall 0.1 s behind again, a trip more, also
    ended. How well it tracks afterwards is docs/network.md's outage row (a quiet machine's). The
    outage is 1 s of wall time; in sim time it lasts as long as the sim stepped through it, less on a
    busy host (0.55 s of torque off seen under CI's load, 0.9 s quiet)."""
    _need()
    row = network.run(network.Setting(outage_s=1.0), tmp_path / "outage", duration=8.0, outage_at_s=3.0)
    assert row["watchdog_trips"] >= 1 and row["torque_off_s"] > 0.25
    _torque_back_after_every_trip(tmp_path / "outage", row["watchdog_trips"])


def test_a_delayed_link(tmp_path):
    _need(delay=True)
    row = network.run(network.Setting(delay_ms=2.0), tmp_path / "delay", duration=6.0)
    assert row["ee_error_last_2s_mm"] < 10.0


def test_where_a_tool_is_missing_the_reason_is_one_line(monkeypatch):
    monkeypatch.setattr(network.os, "geteuid", lambda: 1000)
    reason = network.missing_tools()
    assert reason == "needs root (network namespaces)"


def test_our_nodes_send_without_blocking_unless_transports_are_configured():
    from qarm_ros.transport import (
        NONBLOCKING_TRANSPORTS,
        PROFILE_FILES,
        TRANSPORT_SETTINGS,
        nonblocking_sends,
        quick_discovery,
    )

    env: dict[str, str] = {}
    assert nonblocking_sends(env) and env == dict([NONBLOCKING_TRANSPORTS])
    for key in TRANSPORT_SETTINGS:  # the user's own transport set-up is left alone
        env = {key: "theirs"}
        assert not nonblocking_sends(env) and env == {key: "theirs"}
    env = {}  # the package's discovery profile configures no transport: the sends are still made non-blocking
    assert quick_discovery(env) and set(env) == set(PROFILE_FILES) and Path(env[PROFILE_FILES[0]]).is_file()
    assert nonblocking_sends(env) and env[NONBLOCKING_TRANSPORTS[0]] == NONBLOCKING_TRANSPORTS[1]
    for key in PROFILE_FILES:  # a profile of the user's own is theirs: neither is touched
        env = {key: "theirs.xml"}
        assert not quick_discovery(env) and not nonblocking_sends(env) and env == {key: "theirs.xml"}


def _nonblocking_udp_sockets(extra_env: dict[str, str]) -> int:
    """How many of a running sim's UDP sockets are non-blocking (fdinfo flags, O_NONBLOCK), read
    once it says it is up (its participant and sockets exist by then)."""
    import os
    import threading

    from ehgo_control.experiment.run.procs import find_executable

    env = {k: v for k, v in os.environ.items() if k != "FASTDDS_BUILTIN_TRANSPORTS"}
    # As across a link (the suite's LOCALHOST range has rmw_fastrtps choose a loopback-only UDP
    # transport of its own, where no link can go down); the domain stays the test's own.
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", **extra_env)
    proc = subprocess.Popen([str(find_executable("qarm_sim")), "--ros-args", "-p", "record:=false"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    bound = threading.Timer(60.0, proc.kill)  # a sim that never comes up ends the wait
    bound.start()
    try:
        assert proc.stdout is not None
        assert any("QArm twin up" in line for line in proc.stdout), "the sim did not come up"
        flags = []
        for fd in os.listdir(f"/proc/{proc.pid}/fd"):
            try:
                if os.readlink(f"/proc/{proc.pid}/fd/{fd}").startswith("socket:"):
                    info = Path(f"/proc/{proc.pid}/fdinfo/{fd}").read_text()
                    flags.append(int(info.split("flags:")[1].split()[0], 8))
            except OSError:  # closed since listed (a file the sim opened for a moment)
                continue
        return sum(1 for f in flags if f & os.O_NONBLOCK)
    finally:
        bound.cancel()
        proc.terminate()
        proc.wait(timeout=30)


def test_the_sim_s_udp_sends_do_not_block_and_a_user_s_transport_setting_wins():
    assert _nonblocking_udp_sockets({}) >= 1
    assert _nonblocking_udp_sockets({"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"}) == 0
