"""The experiment runner's pieces that need no processes: params merging, scenarios, overrides."""


import pytest
import yaml
from conftest import REPO

from ehgo_control import scenarios
from ehgo_control.experiment.run.procs import ExperimentError, FrozenRecorders, find_executable
from ehgo_control.experiment.run.runner import controller_overrides, node_params
from qarm_ros.transport import isolated_env

CONFIG = REPO / "config"


def test_every_scenario_file_loads_and_names_only_sim_parameters():
    from qarm_sim.settings import PARAMS as SIM_PARAMS

    names = scenarios.available()
    assert {"nominal", "disturbance", "disturbance-joint-1", "disturbance-joint-2", "disturbance-joint-3",
            "payload", "mass-plus-30", "mass-minus-30", "encoder-noise", "command-delay"} <= set(names)
    for name in names:
        scen = scenarios.load(name)
        assert scen.description
        assert set(scen.sim) <= set(SIM_PARAMS), (name, set(scen.sim) - set(SIM_PARAMS))


def test_disturbance_joint_k_disturbs_joint_k_only():
    for k in (1, 2, 3):
        sim = scenarios.load(f"disturbance-joint-{k}").sim
        assert [bool(v) for v in sim["disturbance_enabled"]] == [i == k - 1 for i in range(4)]


def test_bad_scenario_files_are_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim: {x: 1}\nwhat: 2\n")
    with pytest.raises(scenarios.ScenarioError, match="unknown key"):
        scenarios.load(str(bad))
    with pytest.raises(scenarios.ScenarioError, match="unknown scenario 'nope'"):
        scenarios.load("nope")


def test_node_params_merge_the_scenario_over_the_config():
    merged = node_params(CONFIG / "qarm_sim.yaml", "qarm_sim", {"payload_mass": 0.35, "record": False})
    params = merged["/**/qarm_sim"]["ros__parameters"]
    assert params["payload_mass"] == 0.35 and params["record"] is False
    assert params["control_rate_hz"] == 500.0
    assert yaml.safe_load(yaml.safe_dump(merged)) == merged  # writable as the node's params file, as is


def test_the_oracle_is_told_what_the_twin_is():
    over = controller_overrides("computed_torque", {"mass_scale": 1.3, "disturbance_enabled": [True] * 4,
                                                    "record": True})
    assert over == {"mode": "computed_torque", "oracle_mass_scale": 1.3, "oracle_disturbance_enabled": [True] * 4}
    assert controller_overrides("pid", {"mass_scale": 1.3}) == {"mode": "pid"}
    with pytest.raises(ExperimentError, match="--controller"):
        controller_overrides("lqr", {})


def test_find_executable_uses_the_ament_index():
    path = find_executable("qarm_sim")
    assert path.name == "qarm_sim" and path.parent.name == "qarm_ehgo"
    with pytest.raises(ExperimentError, match="not found"):
        find_executable("no_such_node")


def test_isolate_env_gives_a_private_domain_on_localhost_and_keeps_a_chosen_one():
    domains = {isolated_env({})["ROS_DOMAIN_ID"] for _ in range(20)}
    assert all(110 <= int(d) <= 200 for d in domains) and len(domains) > 1  # random, off the default 0
    env = isolated_env({})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert isolated_env({"ROS_DOMAIN_ID": "42"})["ROS_DOMAIN_ID"] == "42"


def test_each_xdist_worker_gets_its_own_domain_apart_from_the_session_s():
    from qarm_ros.transport import worker_domain

    for base in (1, 50, 99, 100):
        ids = [worker_domain(base, f"gw{k}", 1, 100) for k in range(8)]
        assert len({base, *ids}) == 9 and all(1 <= d <= 100 for d in ids)


class _Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class _Watcher:
    """What wait_end reads of the runner's node: the arm's diagnostics, as a lockstep sim whose controller
    hangs would send them (sim time creeping one period per lockstep timeout, missed commands rising), and
    the newest state the recorder holds (which, with `lost_link`, moves on while the diagnostics stop)."""

    def __init__(self, clock: _Clock, hang_at: float, silent: bool = False, lost_link: float = 0.0) -> None:
        self.clock, self.hang_at, self.silent, self.lost_link = clock, hang_at, silent, lost_link
        self.recorded = 0.0
        self.sim: dict[str, str] = {"sim_time": "0.0", "missed_commands": "0"}
        self.sim_seen = clock.now
        self.error = 0.0
        self.frozen = FrozenRecorders()

    def recorded_s(self) -> float:
        return self.recorded

    def spin(self, seconds: float) -> None:
        self.clock.now += seconds
        t, missed = float(self.sim["sim_time"]), int(self.sim["missed_commands"])
        self.recorded = self.recorded + self.lost_link if self.lost_link and t >= self.hang_at else t
        if t < self.hang_at:
            t += 0.05  # 0.5x real time: a busy machine
        elif not self.silent:
            t, missed = t + 0.0002, missed + 1  # a period stepped torque-off every 0.1 s (a short timeout)
        else:
            return
        self.sim = {"sim_time": f"{t}", "missed_commands": str(missed)}
        self.sim_seen = self.clock.now

    def recorder_died(self) -> None:
        return None


@pytest.mark.parametrize("silent", [False, True])
def test_a_loop_that_stops_moving_is_a_fault_named_by_what_the_arm_says(monkeypatch, silent):
    """A node that hangs without being stopped (no state T to see): the loop's sim time stops moving, and
    the run stops after STALL_S of wall time, naming the controller (missed commands) or the arm (silent)."""
    from ehgo_control.experiment.run import graph
    from ehgo_control.experiment.run.procs import RunFault

    clock = _Clock()
    monkeypatch.setattr(graph.time, "monotonic", clock)
    watcher = _Watcher(clock, hang_at=3.0, silent=silent)
    start = clock.now
    with pytest.raises(RunFault) as err:
        graph.wait_end(watcher, [], 16.0, False, 600.0)  # type: ignore[arg-type]
    hung = start + 3.0 / 0.05 * 0.1
    assert graph.STALL_S < clock.now - hung < graph.STALL_S + 1.0
    text = str(err.value)
    assert "the loop stopped moving" in text
    assert ("says nothing" in text) if silent else ("the controller does not answer" in text)


@pytest.mark.parametrize("step", [0.05, 0.0002])
def test_a_loop_the_recorder_sees_moving_is_no_stall_whatever_the_arm_s_diagnostics_say(monkeypatch, step):
    """From 3 s on the arm's diagnostics stop (lost on their way, or not due: published in sim time, by a loop
    held to the pace of a starved recorder), while the recorder takes new states, at 0.05 s or at one tenth
    of a period per 0.1 s of wall time, with no command missed: the loop moves, and the run ends normally."""
    from ehgo_control.experiment.run import graph

    clock = _Clock()
    monkeypatch.setattr(graph.time, "monotonic", clock)
    watcher = _Watcher(clock, hang_at=3.0, silent=True, lost_link=step)
    graph.wait_end(watcher, [], 3.5, False, 1e6)  # type: ignore[arg-type]
    assert watcher.recorded >= 3.5 - 1e-9 and float(watcher.sim["sim_time"]) < 3.1


def test_a_slow_loop_is_no_stall(monkeypatch):
    """At a tenth of real time (a very busy machine) the loop still moves: the run ends normally."""
    from ehgo_control.experiment.run import graph

    clock = _Clock()
    monkeypatch.setattr(graph.time, "monotonic", clock)
    watcher = _Watcher(clock, hang_at=1e9)
    real = watcher.spin

    def slow(seconds: float) -> None:
        real(seconds)
        watcher.sim["sim_time"] = f"{float(watcher.sim['sim_time']) - 0.04}"  # 0.01 s per 0.1 s

    watcher.spin = slow  # type: ignore[method-assign]
    graph.wait_end(watcher, [], 2.0, False, 600.0)  # type: ignore[arg-type]
    assert float(watcher.sim["sim_time"]) >= 2.0


def _until(condition, what: str) -> None:
    """Poll a kernel state change (a signal's effect), bounded."""
    import time

    end = time.monotonic() + 30.0
    while not condition():
        assert time.monotonic() < end, what
        time.sleep(0.01)


def test_a_node_stopped_for_frozen_s_is_killed_and_named_a_shorter_stop_is_ridden_out(tmp_path):
    import signal
    import subprocess
    import sys

    from ehgo_control.experiment.run.procs import FROZEN_S, NodeFault, NodeProc, check_alive, frozen

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    node = NodeProc("ehgo_controller", child, tmp_path / "ehgo_controller.log")
    now = 1000.0
    try:
        check_alive([node], now)
        child.send_signal(signal.SIGSTOP)
        _until(lambda: frozen(child.pid), "stopped")
        check_alive([node], now)  # first seen stopped
        check_alive([node], now + FROZEN_S - 1.0)  # a stall: ridden out
        child.send_signal(signal.SIGCONT)
        _until(lambda: not frozen(child.pid), "continued")
        check_alive([node], now + FROZEN_S - 0.5)  # running again: the count starts over
        child.send_signal(signal.SIGSTOP)
        _until(lambda: frozen(child.pid), "stopped again")
        check_alive([node], now + FROZEN_S)
        check_alive([node], now + 2 * FROZEN_S - 0.1)
        with pytest.raises(NodeFault) as err:
            check_alive([node], now + 2 * FROZEN_S)
        assert err.value.name == "ehgo_controller" and "frozen" in str(err.value)
        assert child.poll() == -signal.SIGKILL
    finally:
        child.kill()
        child.wait()


def test_a_frozen_recorder_is_killed_only_once_the_run_waits_on_it(tmp_path, capsys):
    import os
    import signal
    import subprocess
    import sys

    from ehgo_control.experiment.run.procs import FROZEN_S, NodeProc, frozen, process_state, recorder_pids

    arm = subprocess.Popen([sys.executable, "-c", "import subprocess, sys; subprocess.Popen([sys.executable, '-c', "
                            "'import time; time.sleep(120)', 'recorder']).wait()"])
    node = NodeProc("qarm_sim", arm, tmp_path / "qarm_sim.log")
    try:
        _until(lambda: len(recorder_pids([node])) == 1, "the arm's recorder")
        (rec,) = recorder_pids([node])
        os.kill(rec, signal.SIGSTOP)
        _until(lambda: frozen(rec), "stopped")
        watch, now = FrozenRecorders(), 1000.0
        watch.check([node], waited_on=False, now=now)
        watch.check([node], waited_on=False, now=now + 10 * FROZEN_S)  # the loop runs on without it: left
        assert frozen(rec)
        watch.check([node], waited_on=True, now=now + FROZEN_S - 0.1)
        assert frozen(rec)
        watch.check([node], waited_on=True, now=now + FROZEN_S)
        _until(lambda: process_state(rec) in (None, "Z"), "killed")
        assert "the recorder" in capsys.readouterr().err
    finally:
        arm.kill()
        arm.wait()
