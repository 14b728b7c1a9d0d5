"""One experiment end to end (`run_one`), one process per node.

Each node is started as `ros2 run qarm_ehgo <exe>` starts it: the launcher found through
the ament index (<prefix>/lib/qarm_ehgo/<exe>), with its YAML from config/ merged with
the scenario's overrides (the merged files are kept in the run folder). With --composed
the three nodes run in one `closed_loop` process, given the same files. The runner waits
until the graph is matched, un-pauses the sim, shows progress, stops every node with
SIGINT at the end, waits for the bag to be finished, then analyses it.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ehgo_control.analysis import figure_pool
from ehgo_control.control.controllers import MODES, ORACLE_KEYS
from ehgo_control.control.gain_files import GAINS_FILES as GAINS
from ehgo_control.control.gain_files import NODE, gains_mode, gains_path
from ehgo_control.control.gains import GainError
from ehgo_control.experiment.run.procs import (
    ExperimentError,
    NodeFault,
    NodeProc,
    RunFault,
    cpu_by_node,
    fault_of,
    find_executable,
    recorder_pids,
    stop,
    wait_gone,
)
from ehgo_control.recording.mcap_files import FAULT_FILE
from ehgo_control.scenarios import Scenario
from ehgo_control.viewing.video_options import VideoOptions
from qarm_ros.files import config_dir, params_file, params_file_values
from qarm_ros.interface import HIL_ARM
from qarm_ros.provenance import git_commit, utc_stamp
from qarm_ros.transport import PROFILE_FILES, isolated_env
from qarm_sim.hil.settings import PARAMS as HIL_PARAMS

if TYPE_CHECKING:
    from ehgo_control.experiment.run.graph import GraphWatcher

__all__ = ["ARMS", "ExperimentError", "RunSpec", "find_executable", "run_one"]
CONTROLLERS = MODES
ARMS = ("sim", "hil-twin")  # the twin's node, or the real arm's node on the twin board
GRAPH_FILE = "graph.json"  # the run's subscriptions by topic once matched (what each message is delivered to)
CPU_FILE = "cpu.json"  # each process's share of a core while the loop stepped


def controller_overrides(controller: str, sim: dict[str, Any]) -> dict[str, Any]:
    """Parameters that select a controller; the oracle is told what the twin is."""
    if controller not in CONTROLLERS:
        raise ExperimentError(f"--controller must be one of {CONTROLLERS}, got {controller!r}")
    out: dict[str, Any] = {"mode": controller}
    if controller == "computed_torque":
        out.update({key: sim[name] for key, name in ORACLE_KEYS.items() if name in sim})
    return out


def node_params(base_file: Path, node: str, overrides: dict[str, Any]) -> dict[str, Any]:
    return params_file(node, {**params_file_values(base_file, node), **overrides})


@dataclass
class RunSpec:
    scenario: Scenario
    gains: str
    duration: float
    clock: str = "lockstep"
    real_time_factor: float = 1.0
    out: Path | None = None
    controller: str = "ehgo"
    extra_sim: dict[str, Any] = field(default_factory=dict)
    extra_controller: dict[str, Any] = field(default_factory=dict)
    progress: bool = True
    timeout_s: float = 600.0
    composed: bool = False  # one closed_loop process instead of one process per node
    namespace: str = "/qarm"  # another arm in the same domain: another namespace, and publish_clock False
    publish_clock: bool = True
    controller_exe: str | None = None  # a controller of the user's: the command that starts it (e.g. ros2 run ...)
    name: str | None = None  # its name in tables (default: from the command)
    graph_timeout_s: float = 60.0  # wall seconds for every node to come up and match
    video: VideoOptions | None = None  # render the run after it (analyze_run --video)
    arm: str = "sim"  # ARMS: hil-twin runs qarm_hil on the twin board in place of qarm_sim (wall clock)
    loop_qos: str = "reliable"  # interface.LOOP_QOS, on every node of the loop

    @property
    def label(self) -> str:
        """The controller's name in run folders, tables and metrics."""
        if self.controller_exe is None:
            return self.controller
        return self.name or own_name(self.controller_exe)


def own_name(command: str) -> str:
    """A short name for a controller command: its executable (ros2 run pkg exe: exe; a path: its stem)."""
    words = shlex.split(command)
    if len(words) >= 4 and Path(words[0]).name == "ros2" and words[1] == "run":
        return words[3]
    script = next((w for w in words if w.endswith(".py")), words[0] if words else "own")
    return Path(script).stem


def gains_file(gains: str) -> Path:
    try:
        return gains_path(gains)
    except GainError as exc:
        raise ExperimentError(f"--gains: {exc}") from None


def selected_controller(gains: str) -> str:
    """The controller a gain set selects (its file's mode, else ehgo): run_experiment without --controller."""
    try:
        return gains_mode(gains)
    except GainError as exc:
        raise ExperimentError(f"--gains: {exc}") from None


def run_folder(spec: RunSpec) -> Path:
    if spec.out is not None:
        return spec.out
    stamp = utc_stamp(precise=True)
    label = Path(spec.gains).stem if spec.gains not in GAINS else spec.gains
    return Path("runs") / f"{stamp}_{spec.scenario.name}_{spec.label}_{label}"


def own_command(command: str) -> list[str]:
    """The words of a --controller-exe command, its program found on PATH (or as a path)."""
    words = shlex.split(command)
    if not words:
        raise ExperimentError("--controller-exe: empty command")
    program = shutil.which(words[0]) or (words[0] if Path(words[0]).is_file() else None)
    if program is None:
        raise ExperimentError(f"--controller-exe: {words[0]!r} is not on PATH nor a file")
    return [program, *words[1:]]


def hil_twin_params(sim_over: dict[str, Any], twin_file: Path) -> dict[str, Any]:
    """qarm_hil's parameters for a run on the twin board: the twin's that a real arm shares (the
    disturbance is injected by the node, as on the arm), the twin itself in `twin_file`, and max_duty 1
    (the board is the twin: the run compares the path through the HIL node, not the safety margins)."""
    shared = {k: v for k, v in sim_over.items() if k in HIL_PARAMS}
    return {**shared, "clock_mode": "wall", "start_paused": False, "real_time_factor": 1.0, "board": "twin",
            "twin_params_file": str(twin_file), "start_on_loop": True, "max_duty": 1.0,
            "supervisor_log": str(twin_file.parent.parent / "logs" / "board_supervisor.log")}


def twin_only(sim_over: dict[str, Any]) -> dict[str, Any]:
    """The twin behind the board: its physics, without the disturbance (the HIL node injects it)."""
    return {**{k: v for k, v in sim_over.items() if not k.startswith("disturbance_")},
            "disturbance_enabled": [False] * 4}


def run_one(spec: RunSpec) -> tuple[Path, dict[str, Any]]:
    """Run one experiment; return its folder and metrics. Raises ExperimentError."""
    folder = run_folder(spec).resolve()
    (folder / "params").mkdir(parents=True, exist_ok=True)
    (folder / "logs").mkdir(parents=True, exist_ok=True)
    scen = spec.scenario
    cfg = config_dir()
    run_info = {
        "scenario": scen.name,
        "gains": "own" if spec.controller_exe else (spec.gains if spec.gains in GAINS else str(spec.gains)),
        "controller": spec.label, "controller_exe": spec.controller_exe or "", "clock": spec.clock,
        "duration_s": spec.duration,
        "layout": "composed" if spec.composed else "processes", "namespace": spec.namespace,
        "transient_s": scen.transient_s, "git_commit": git_commit(), "arm": spec.arm,
        "runner": " ".join(sys.argv),
    }
    sim_over = {**scen.sim, **spec.extra_sim, "clock_mode": spec.clock, "real_time_factor": spec.real_time_factor,
                "max_sim_time": spec.duration, "start_paused": True, "record": True, "record_dir": str(folder),
                "scenario": scen.name, "publish_clock": spec.publish_clock, "loop_qos": spec.loop_qos}
    if spec.controller == "position":
        sim_over["joint_modes"] = ["position"] * 4
    arm = check_arm(spec)
    twin = sim_over if arm == "qarm_sim" else twin_only(sim_over)
    files = {
        "qarm_sim": node_params(cfg / "qarm_sim.yaml", "qarm_sim", twin),
        NODE: node_params(gains_file(spec.gains), NODE,
                                       {**scen.controller, **controller_overrides(spec.controller, sim_over),
                                        **spec.extra_controller, "wait_for_reference": True,
                                        "loop_qos": spec.loop_qos}),
        "trajectory": node_params(cfg / "trajectory.yaml", "trajectory",
                                  {**scen.trajectory, "loop_qos": spec.loop_qos}),
    }
    if arm != "qarm_sim":
        twin_file = folder / "params" / "qarm_sim.yaml"
        files[arm] = node_params(cfg / "qarm_hil.yaml", arm, hil_twin_params(sim_over, twin_file))
    env = dict(isolated_env(os.environ.copy()))
    env["QARM_EHGO_RUN_INFO"] = json.dumps(run_info)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", *PROFILE_FILES)
                       if k in env})
    procs: list[NodeProc] = []
    watcher: GraphWatcher | None = None
    fault: RunFault | None = None
    recorders: list[int] = []
    pfiles = {}
    for node, data in files.items():
        pfiles[node] = folder / "params" / f"{node}.yaml"
        pfiles[node].write_text(yaml.safe_dump(data, sort_keys=False))
    if spec.controller_exe is not None and spec.composed:
        raise ExperimentError("--controller-exe runs the controller in its own process: drop --composed")
    layout = {"closed_loop": list(files)} if spec.composed else {n: [n] for n in ("ehgo_controller", "trajectory",
                                                                                    arm)}
    try:
        for exe, nodes in layout.items():
            log = folder / "logs" / f"{exe}.log"
            if exe == "ehgo_controller" and spec.controller_exe is not None:
                log = folder / "logs" / f"{spec.label}.log"
                cmd = [*own_command(spec.controller_exe), "--ros-args", "-r", f"__ns:={spec.namespace}"]
            else:
                cmd = [str(find_executable(exe)), "--ros-args", "-r", f"__ns:={spec.namespace}"]
                for node in nodes:
                    cmd += ["--params-file", str(pfiles[node])]
            handle = open(log, "wb")  # noqa: SIM115 - owned by the child
            procs.append(NodeProc(exe, subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT, env=env), log))
        from ehgo_control.experiment.run import graph  # rclpy only now, while the nodes import theirs

        # The figures' workers import matplotlib, and the readers their modules, while the nodes start: a
        # wall-clock loop (a real arm's) runs from its first state, and a second or more of CPU taken from
        # its first seconds stalls the controller on 2 cores.
        figure_pool.shared().warm()
        from ehgo_control.analysis.analyze import analyze  # the readers, imported ahead (0.3 s not spent after)

        watcher = graph.GraphWatcher(spec.namespace, spec.publish_clock)
        try:
            graph.wait_graph(watcher, procs, spec.controller, spec.graph_timeout_s, own=spec.controller_exe is not None)
            recorders = recorder_pids(procs)  # known while the arm lives: an orphan is waited for after a fault
            answer = "joint_position_cmd" if spec.controller == "position" else "joint_effort_cmd"
            graph.wait_first_answer(watcher, answer, procs)
            (folder / GRAPH_FILE).write_text(json.dumps({"subscriptions": watcher.subscriptions()}, indent=2))
            watcher.unpause()
        except ExperimentError as exc:  # a wait that failed is named by the node behind it, when one is
            fault = exc if isinstance(exc, RunFault) else fault_of(procs)
            if fault is None:
                raise
            raise ExperimentError(fault.line("during start-up, before the clock started: nothing to analyse")) from None
        started, cpu0 = time.monotonic(), cpu_by_node(procs)
        try:
            graph.wait_end(watcher, procs, spec.duration, spec.progress, spec.timeout_s)
        except RunFault as exc:  # the run stops there; what was recorded is analysed (INCOMPLETE)
            fault = exc
            when = f"at sim time {float(watcher.sim.get('sim_time', 0.0)):.3f} s: the run stops there"
            sys.stderr.write(f"{chr(10) if spec.progress else ''}warning: {exc.line(when)}\n")
            (folder / FAULT_FILE).write_text(exc.line(when) + "\n")
        else:
            stepping = time.monotonic() - started
            cpu1 = cpu_by_node(procs)
            share = {k: (cpu1[k] - cpu0.get(k, 0.0)) / stepping for k in cpu1} if stepping > 0 else {}
            (folder / CPU_FILE).write_text(json.dumps({"stepping_wall_s": stepping, "cpu_share": share}, indent=2))
            graph.wait_recorder(watcher, procs, lockstep=spec.clock == "lockstep")
    finally:
        stop(procs)
        if watcher is not None:
            watcher.close()
    wait_gone(recorders)  # the arm's recorder, orphaned if the arm died, finishes its bag when it sees that
    for p in procs:
        if isinstance(fault, NodeFault) and fault.name == p.name:
            continue  # said
        if p.proc.returncode not in (0, -signal.SIGINT, None):
            # The run itself completed and its bag is finished; say so, but keep the results.
            sys.stderr.write(f"warning: node {p.name} did not stop cleanly on SIGINT "
                             f"(exit code {p.proc.returncode}); its log: {p.log}\n")
    metrics = analyze(folder, figures=True, quiet=True, video=spec.video, pool=figure_pool.shared())
    return folder, metrics


def check_arm(spec: RunSpec) -> str:
    """The arm's executable for spec.arm; ExperimentError for a combination a real arm's node cannot run."""
    if spec.arm not in ARMS:
        raise ExperimentError(f"--arm must be one of {ARMS}, got {spec.arm!r}")
    if spec.loop_qos != "reliable" and spec.clock == "lockstep":
        raise ExperimentError(f"--loop-qos {spec.loop_qos} is for a wall-clock loop over a link: add --clock wall")
    if spec.arm == "sim":
        return "qarm_sim"
    if spec.clock != "wall":
        raise ExperimentError("--arm hil-twin runs on the wall clock, as a real arm: drop --clock lockstep")
    if spec.composed:
        raise ExperimentError("--arm hil-twin runs the arm's node in its own process: drop --composed")
    if spec.controller == "computed_torque":
        raise ExperimentError("--arm hil-twin: computed_torque reads the twin's ground truth, which a real arm has not")
    return HIL_ARM
