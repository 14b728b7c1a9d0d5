"""Faults, each bounded: a stalled or killed recorder, a killed controller, sim or trajectory.

Stalls and kills are injected with signals at known points of a run (the fault itself is the
only thing timed); everything else waits on events: the sim's own sim time, counters, the graph.
Nodes killed in one executor: ros/test_node_faults.py.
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
from conftest import RUN, RunWatch

from ehgo_control.recording.cdr_views import Bag
from ehgo_control.recording.fast_read import read_topics
from ehgo_control.testing.harness import ros_session
from qarm_ros.qos import LOOP_DEPTH


def _recorder_pid(folder: Path, timeout: float = 60.0) -> int:
    """The recorder writing into `folder` (its command line names it)."""
    return _node_pid("ehgo_control.recording.recorder_node", f"output_dir:={folder}", timeout)


def _node_pid(module: str, mark: str | Path, timeout: float = 60.0) -> int:
    """The process whose command line holds `module` and `mark` (a node's params file names its run folder)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                cmd = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if module.encode() in cmd and str(mark).encode() in cmd:
                return int(proc.name)
        time.sleep(0.05)
    raise AssertionError(f"no {module} with {mark}")


def _stalled_run(tmp_path: Path, backpressure: bool, stalls: int = 1, stall_s: float = 2.0,
                 duration_s: float = 5.0) -> tuple[subprocess.CompletedProcess[str], dict]:
    scen = tmp_path / "stall.yaml"
    scen.write_text(yaml.safe_dump({"description": "nominal, recorder stalled", "duration_s": duration_s,
                                    "sim": {"record_backpressure": backpressure}}))
    out = tmp_path / "run"
    proc = subprocess.Popen([RUN, "--scenario", str(scen), "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pid = _recorder_pid(out)
    with ros_session() as ros:
        watch = RunWatch(ros)
        watch.until_sim_time(1.0, proc)
        if not backpressure:  # held until the sim has stepped 3 histories on: a loss whatever the machine's speed
            os.kill(pid, signal.SIGSTOP)
            watch.until_sim_time(watch.sim_time + 3 * LOOP_DEPTH / 500.0, proc)
            os.kill(pid, signal.SIGCONT)
    for _ in range(stalls if backpressure else 0):  # a page-fault storm or a slow disk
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
    assert m["messages"]["/qarm/joint_states"] >= m["sim_published"]["joint_states"] >= 6001
    # What the run holds, by stamp: every state of the 12 s, each with its answers. (Message counts are not
    # it: a state the sim sent again while an answer was held up is one state, and may get one answer.)
    topics, _counts = read_topics(Bag(next((tmp_path / "run").glob("*.mcap"))))
    states = topics["joint_states"].stamps
    assert len(states) == 6001 and states[-1] == 12_000_000_000
    for topic in ("joint_effort_cmd", "controller_state", "observer_state", "ground_truth", "pwm_duty"):
        np.testing.assert_array_equal(topics[topic].stamps, states, err_msg=topic)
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
    with ros_session() as ros:
        RunWatch(ros).until_sim_time(1.5, proc)
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 3, stderr[-2000:]
    assert "PASS" not in stdout and "INCOMPLETE" in stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["recovered"] and not m["recording_complete"]
    assert m["scenario"] == "disturbance" and m["gains"] == "tuned"  # written at the start, kept
    assert m["duration_s"] > 0.5
    assert (out / "recovered").is_dir()


def test_a_recorder_killed_during_start_up_is_named_at_once(tmp_path):
    """Killed as soon as the sim starts it: the run says the recorder died, and when, without waiting for the
    graph's timeout (ten minutes here: a wait for it would end the test's own timeout first)."""
    out = tmp_path / "run"
    proc = subprocess.Popen([RUN, "--duration", "2", "--graph-timeout", "600", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    os.kill(_recorder_pid(out), signal.SIGKILL)
    _stdout, stderr = proc.communicate(timeout=240)
    assert proc.returncode == 1, stderr[-2000:]
    lines = [ln for ln in stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "the recorder died (exit code -9) at sim time 0.000 s" in lines[0], stderr[-2000:]


@pytest.mark.parametrize("bad", [{"record_backpressure": "yes"}])
def test_the_backpressure_switch_is_a_boolean(tmp_path, bad):
    scen = tmp_path / "bad.yaml"
    scen.write_text(yaml.safe_dump({"sim": bad, "duration_s": 1.0}))
    res = subprocess.run([RUN, "--scenario", str(scen), "--out", str(tmp_path / "run"), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode != 0


@pytest.fixture
def small_disk(tmp_path):
    """A 4 MiB tmpfs under tmp_path: about 8 s of a run's bag. Skips where it cannot be mounted."""
    mount = tmp_path / "disk"
    mount.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {res.stderr.strip()[:120]}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_disk_that_fills_up_ends_the_recording_finished_and_the_run_incomplete(small_disk, tmp_path):
    """The recorder stops while the bag can still be finished (bag_writer's reserve): one line says
    when and why, the run goes on to its end (the sim and the controller never notice), the exit code
    is INCOMPLETE's with INCOMPLETE claims, and the bag up to there opens in rosbags and analyze_run."""
    from rosbags.highlevel import AnyReader

    from ehgo_control.experiment.cli import INCOMPLETE
    from ehgo_control.recording.fast_read import STORE

    out = small_disk / "run"
    res = subprocess.run([RUN, "--duration", "16", "--out", str(out), "--no-progress"], capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == INCOMPLETE, res.stderr[-2000:]
    said = [line for line in res.stderr.splitlines() if "recording stopped" in line]
    assert len(said) == 1 and "the disk is nearly full" in said[0] and "finished up to there" in said[0]
    assert "INCOMPLETE" in res.stdout and "Traceback" not in res.stderr
    for log in (out / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(errors="replace"), log
    metrics = json.loads((out / "metrics.json").read_text())
    assert not metrics["recording_complete"] and metrics["missing_tail_samples"] > 0
    assert metrics["sim_published"]["joint_states"] < 8001  # the recording ended before the run did
    with AnyReader([out], default_typestore=STORE) as reader:  # finished: metadata.yaml and the summary
        con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
        assert sum(1 for _ in reader.messages(connections=con)) == metrics["messages"]["/qarm/joint_states"]
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(out), str(copy)], check=True)
    again = subprocess.run([str(Path(RUN).with_name("analyze_run")), str(copy)], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0 and "INCOMPLETE recording" in again.stdout, again.stderr[-2000:]



@pytest.mark.parametrize(("module", "name"), [("controller_node", "ehgo_controller"), ("sim_node", "qarm_sim"),
                                              ("recorder_node", "recorder")])
def test_a_node_frozen_for_good_mid_run_is_named_and_the_run_ends_incomplete(tmp_path, module, name):
    """SIGSTOP, never continued: after procs.FROZEN_S the node is killed and named in one line, the run stops
    (a recorder frozen while lockstep waits for it ends the recording), what was recorded is analysed,
    INCOMPLETE, exit 3, with no wait for any timeout (the run's 16 s would take hours at one torque-off step
    per lockstep timeout)."""
    from ehgo_control.experiment.cli import INCOMPLETE

    out = tmp_path / "run"
    proc = subprocess.Popen([RUN, "--duration", "16", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pid = _recorder_pid(out) if name == "recorder" else _node_pid(module, out)
        with ros_session() as ros:
            watch = RunWatch(ros)
            watch.until_sim_time(1.0, proc)
        os.kill(pid, signal.SIGSTOP)
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == INCOMPLETE, stderr[-2000:]
    said = [ln for ln in stderr.splitlines() if "was frozen" in ln]  # (the test's folder names "frozen" too)
    assert len(said) == 1, stderr[-2000:]
    assert ("the recorder" if name == "recorder" else f"node {name} was frozen") in said[0]
    assert "Traceback" not in stderr and "INCOMPLETE" in stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert not metrics["recording_complete"] and metrics["missing_tail_samples"] > 0
    assert name in metrics["fault"]
