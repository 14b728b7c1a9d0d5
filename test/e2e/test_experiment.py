"""scripts/run_experiment end to end: every node its own process, recorded, analysed."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import REPO, RUN, RunWatch
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from ehgo_control.recording.bag_reader import load_run
from ehgo_control.testing.harness import ros_session

STORE = get_typestore(Stores.ROS2_JAZZY)
SHORT_RUN = pytest.mark.xdist_group("short_run")  # tests of the module's run: one worker, one run


def run_experiment(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([RUN, "--no-progress", *args], capture_output=True, text=True, timeout=timeout,
                          env=os.environ.copy())


def joint_positions(folder: Path) -> np.ndarray:
    with AnyReader([folder], default_typestore=STORE) as reader:
        con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
        rows = {}
        for c, _t, raw in reader.messages(connections=con):
            m: Any = reader.deserialize(raw, c.msgtype)
            rows[(m.header.stamp.sec, m.header.stamp.nanosec)] = tuple(m.position)
    return np.array([rows[k] for k in sorted(rows)])


def stamps_of(folder: Path, topic: str) -> list[tuple[int, int]]:
    """The header stamps of `topic`, in the bag's order."""
    with AnyReader([folder], default_typestore=STORE) as reader:
        con = [c for c in reader.connections if c.topic == topic]
        stamps = []
        for c, _t, raw in reader.messages(connections=con):
            m: Any = reader.deserialize(raw, c.msgtype)
            stamps.append((m.header.stamp.sec, m.header.stamp.nanosec))
        return stamps


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("short") / "run"
    res = run_experiment("--duration", "4", "--out", str(out))
    return out, res


@SHORT_RUN
def test_short_run_records_and_meets_the_tuned_bounds(short_run):
    out, res = short_run
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Paper's claims vs this run" in res.stdout
    assert (out / "metadata.yaml").is_file()
    bag = next(out.glob("*.mcap"))
    assert bag.stat().st_size > 10_000
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "disturbance" and metrics["gains"] == "tuned"
    assert max(metrics["joint_error_max_rad"].values()) < 0.003
    assert metrics["ee_error_max_m"] < 0.002
    assert all(row["pass"] for row in metrics["claims"])
    assert metrics["missing_topics"] == []
    counts = metrics["messages"]
    assert counts["/qarm/joint_states"] >= 2001
    assert counts["/qarm/controller_status"] >= 39  # 10 Hz over 4 s
    published = metrics["sim_published"]  # the sim's own counts, from its last diagnostics
    for topic in ("joint_states", "ground_truth", "diagnostics"):
        assert counts[f"/qarm/{topic}"] == published[topic], topic  # no message lost at 500 Hz
    assert counts["/clock"] == published["/clock"]
    # One answer per state. A lockstep state the controller was slow to answer (0.2 s of wall time, a busy
    # machine) goes out again, joint_states only, and is answered again with the same command and stamp.
    states = counts["/qarm/ground_truth"]
    again = counts["/qarm/joint_states"] - states
    for topic in ("joint_effort_cmd", "controller_state"):
        stamps = stamps_of(bag.parent, f"/qarm/{topic}")
        assert len(set(stamps)) == states, topic
        assert len(stamps) - states <= again, topic
    for fig in ("fig3_path", "fig4_joints", "fig5_estimates", "fig6_xy", "fig8_control"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 5_000
    info = metrics["run_info"]
    assert info["mjcf_sha256"] and info["scenario"] == "disturbance"
    # The graph as matched (what each message was delivered to): the benchmark's step split reads it.
    graph = json.loads((out / "graph.json").read_text())["subscriptions"]
    assert graph["/qarm/joint_states"] == ["ehgo_controller", "recorder", "trajectory"]
    assert graph["/qarm/joint_effort_cmd"] == ["qarm_sim", "recorder"]
    assert graph["/clock"] == ["ehgo_controller", "recorder", "trajectory"]  # their sim time; the recording


@SHORT_RUN
def test_observer_rerun_offline_reproduces_the_recorded_estimates(short_run):
    out, _res = short_run
    res = subprocess.run([str(REPO / "scripts" / "replay_run"), str(out), "--observer-only"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if "sigma_vs_recorded_rms" in ln)
    assert all(float(v) < 1e-9 for v in line.split()[1:])  # same cores, same inputs, same numbers
    gains = out / "params" / "other_gains.yaml"
    gains.write_text(yaml.safe_dump({"/**/ehgo_controller": {"ros__parameters": {
        f"{j}.epsilon": 0.02 for j in ("base_joint", "shoulder_joint", "arm_joint", "wrist_joint")}}}))
    res = subprocess.run([str(REPO / "scripts" / "replay_run"), str(out), "--observer-only", "--gains", str(gains)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if "sigma_vs_recorded_rms" in ln)
    assert float(line.split()[1]) > 1e-3  # other gains, other estimates


def recording_copy(run: Path, copy: Path) -> Path:
    """The recording of `run` alone (its bag, metadata and params), without what analysis wrote."""
    copy.mkdir()
    for f in [*run.glob("*.mcap"), run / "metadata.yaml"]:
        shutil.copy(f, copy)
    shutil.copytree(run / "params", copy / "params")
    return copy


@SHORT_RUN
def test_analyze_run_draws_only_the_figures_asked_for(short_run, tmp_path):
    out, _res = short_run
    copy = recording_copy(out, tmp_path / "copy")
    res = subprocess.run([str(REPO / "scripts" / "analyze_run"), str(copy), "--figures", "fig8_control", "fig3_path"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (copy / "figures").iterdir()) == ["fig3_path.png", "fig8_control.png"]
    assert list(json.loads((copy / "metrics.json").read_text())["figures"]) == ["fig3_path", "fig8_control"]
    assert json.loads((copy / "metrics.json").read_text())["ee_error_max_m"] == json.loads(
        (out / "metrics.json").read_text())["ee_error_max_m"]


@SHORT_RUN
def test_a_disk_full_at_the_metrics_keeps_the_first_file_or_says_so(short_run, tmp_path, monkeypatch, capsys):
    """metrics.json is written before the figures and replaced whole after them: a disk that fills meanwhile
    keeps the first file (no half file, no .tmp); one that is full from the start leaves a one-line note."""
    import errno

    from ehgo_control.analysis import analyze as module

    out, _res = short_run
    copy = recording_copy(out, tmp_path / "copy")
    real, calls = os.replace, []

    def full_after(n: int) -> Any:
        def replace(src: Any, dst: Any) -> None:
            calls.append(dst)
            if len(calls) > n:
                raise OSError(errno.ENOSPC, "No space left on device", str(src))
            real(src, dst)
        return replace

    monkeypatch.setattr(os, "replace", full_after(1))
    metrics = module.analyze(copy, figures=True, which=("fig3_path",))
    kept = json.loads((copy / "metrics.json").read_text())
    assert len(calls) == 2 and "figures" not in kept and kept["ee_error_max_m"] == metrics["ee_error_max_m"]
    assert metrics["metrics_path"] == str(copy / "metrics.json") and not list(copy.glob("*.tmp"))
    (copy / "metrics.json").unlink()
    calls.clear()
    monkeypatch.setattr(os, "replace", full_after(0))
    metrics = module.analyze(copy, figures=False)
    said = [line for line in capsys.readouterr().out.splitlines() if "metrics not written" in line]
    assert len(said) == 1 and "No space left on device" in said[0] and "metrics_path" not in metrics
    assert not (copy / "metrics.json").exists() and not list(copy.glob("*.tmp"))


POOLED = """
import os, sys
from pathlib import Path
from ehgo_control.analysis import figure_pool
from ehgo_control.analysis.analyze import analyze

pool = figure_pool.FigurePool()
pool.warm()
if sys.argv[2] == "kill":  # the workers die before drawing: this process draws them
    pids = [pool.started().submit(figure_pool._ready).result() for _ in range(pool.workers)]
    for pid in set(pids):
        os.kill(pid, 9)
analyze(Path(sys.argv[1]), quiet=True, pool=pool)
print("workers", pool.workers)
"""


@SHORT_RUN
@pytest.mark.parametrize("workers", ["live", "kill"])
def test_figures_drawn_by_workers_are_the_ones_drawn_here(short_run, tmp_path, workers):
    """analysis.figure_pool (run_experiment's): the same files byte for byte; dead workers cost only time."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: the figures are drawn in the process itself")
    out, _res = short_run
    copy = recording_copy(out, tmp_path / "copy")
    res = subprocess.run([sys.executable, "-c", POOLED, str(copy), workers], capture_output=True, text=True,
                         timeout=180, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    if workers == "live":
        assert "workers 2" in res.stdout and "drawn in this process" not in res.stderr
    else:
        assert "drawn in this process" in res.stderr
    for name in ("fig3_path", "fig4_joints", "fig5_estimates", "fig6_xy", "fig8_control"):
        assert (copy / "figures" / f"{name}.png").read_bytes() == (out / "figures" / f"{name}.png").read_bytes(), name


@SHORT_RUN
def test_analyze_run_compares_runs(short_run, tmp_path):
    out, _res = short_run
    other = tmp_path / "paper"
    assert run_experiment("--duration", "3", "--gains", "paper", "--out", str(other)).returncode == 0
    res = subprocess.run([str(REPO / "scripts" / "analyze_run"), str(out), str(other), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    rows = [line for line in res.stdout.splitlines() if line.startswith("| disturbance | ehgo |")]
    assert [r.split("|")[3].strip() for r in rows] == ["tuned", "paper"]
    errors = [float(r.split("|")[6]) for r in rows]  # ee_err_max_mm
    assert errors[1] > 10 * errors[0]  # the paper's gains track far worse on the twin (docs/design.md)
    assert (tmp_path / "comparison.png").stat().st_size > 5_000


def test_lockstep_runs_are_bit_identical_in_processes_and_composed(tmp_path):
    """Three processes, or the three nodes composed in closed_loop: the same samples, bit for bit. The
    controller is mode kalman on a noisy twin, so that the speed reading goes over the wire as well; the
    offline re-run of its filter on the recorded angles, commands and speed readings gives its estimates."""
    a, b = tmp_path / "a", tmp_path / "b"
    for out, layout in ((a, []), (b, ["--composed"])):
        res = run_experiment("--duration", "1.5", "--scenario", "encoder-noise", "--controller", "kalman",
                             "--out", str(out), *layout)
        assert res.returncode == 0, res.stdout + res.stderr
    assert (b / "logs" / "closed_loop.log").is_file() and not (b / "logs" / "qarm_sim.log").exists()
    ua, ub = load_run(a).u, load_run(b).u  # the float commands (joint_effort_cmd's effort), not the encoders
    assert ua.shape == ub.shape and ua.shape[0] >= 750
    assert np.array_equal(ua, ub)
    res = subprocess.run([str(REPO / "scripts" / "replay_run"), str(a), "--observer-only"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    for key in ("eta2_vs_recorded_rms", "sigma_vs_recorded_rms"):
        line = next(ln for ln in res.stdout.splitlines() if key in ln)
        assert all(float(v) < 1e-9 for v in line.split()[1:]), line


def test_a_node_that_dies_is_named_and_the_recording_is_kept(tmp_path):
    out = tmp_path / "crash"
    proc = subprocess.Popen([RUN, "--no-progress", "--duration", "30", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with ros_session() as ros:
            RunWatch(ros).until_sim_time(0.5, proc)  # the run got going
        pids = subprocess.run(["pgrep", "-f", f"controller_node.*{out}"], capture_output=True, text=True)
        pid = int(pids.stdout.split()[0])
        os.kill(pid, signal.SIGKILL)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert "ehgo_controller" in stderr and "died" in stderr
    assert (out / "metadata.yaml").is_file(), "the partial recording was not finished"
    pos = joint_positions(out)
    assert pos.shape[0] > 100


@pytest.mark.parametrize("bad", [["--scenario", "no-such-scenario"], ["--gains", "/no/such.yaml"]])
def test_bad_options_are_one_line_errors(bad):
    res = run_experiment(*bad, timeout=60)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    assert "error:" in res.stderr


def test_wall_clock_run_counts_late_commands(tmp_path):
    out = tmp_path / "wall"
    res = run_experiment("--duration", "1.5", "--scenario", "nominal", "--clock", "wall", "--real-time-factor", "0.5",
                         "--out", str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    run = load_run(out)
    assert run.param("qarm_sim", "real_time_factor", None) == 0.5  # --real-time-factor reaches the sim
    diag = run.diagnostics
    assert metrics["late_commands"] == int(diag["late_commands"])  # what the sim counted, carried through
    # How many are late is the machine's load (the wall clock runs on); that they are counted, and within the
    # periods, holds at any load. The late share on a quiet machine is the benchmark's (docs/performance.md).
    assert 0 <= metrics["late_commands"] <= metrics["sim_published"]["joint_states"]
    assert metrics["messages"]["/qarm/joint_effort_cmd"] > 0
    assert metrics["messages"]["/qarm/joint_states"] >= 700
    published = metrics["sim_published"]
    for topic in ("joint_states", "ground_truth", "pwm_duty", "diagnostics", "robot_markers"):
        assert metrics["messages"][f"/qarm/{topic}"] == published[topic], topic
    assert metrics["messages"]["/clock"] == published["/clock"]


def test_a_second_arm_runs_in_its_own_namespace_without_a_clock(tmp_path):
    out = tmp_path / "arm2"
    res = run_experiment("--scenario", "nominal", "--duration", "1.5", "--composed", "--namespace", "/arm2",
                         "--no-clock", "--out", str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    counts = metrics["messages"]
    assert counts["/arm2/joint_states"] == metrics["sim_published"]["joint_states"] >= 751
    assert not any(t.startswith("/qarm/") for t in counts) and counts.get("/clock", 0) == 0
    assert metrics["run_info"]["namespace"] == "/arm2" and metrics["ee_error_max_m"] < 0.003
