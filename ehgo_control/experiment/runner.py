"""`scripts/run_experiment`: the paper's experiments end to end, one process per node.

Each node is started as `ros2 run qarm_ehgo <exe>` starts it: the launcher found through
the ament index (<prefix>/lib/qarm_ehgo/<exe>), with its YAML from config/ merged with
the scenario's overrides (the merged files are kept in the run folder). With --composed
the three nodes run in one `closed_loop` process, given the same files. The runner waits
until the graph is matched, un-pauses the sim, shows progress, stops every node with
SIGINT at the end, waits for the bag to be finished, then analyses it.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ehgo_control.experiment import scenarios
from ehgo_control.experiment.recorder_node import git_commit
from ehgo_control.experiment.scenarios import Scenario, ScenarioError, config_dir

PACKAGE = "qarm_ehgo"
GAINS = {"paper": "ehgo_paper.yaml", "tuned": "ehgo_tuned.yaml"}
CONTROLLERS = ("ehgo", "no_sigma", "pid", "computed_torque", "position")
ORACLE_KEYS = {"mass_scale": "oracle_mass_scale", "payload_mass": "oracle_payload_mass", "xi": "oracle_xi",
               "disturbance_amplitude": "oracle_disturbance_amplitude",
               "disturbance_frequency": "oracle_disturbance_frequency",
               "disturbance_phase": "oracle_disturbance_phase", "disturbance_enabled": "oracle_disturbance_enabled"}


def controller_overrides(controller: str, sim: dict[str, Any]) -> dict[str, Any]:
    """Parameters that select a controller; the oracle is told what the twin is."""
    if controller not in CONTROLLERS:
        raise ExperimentError(f"--controller must be one of {CONTROLLERS}, got {controller!r}")
    out: dict[str, Any] = {"mode": controller}
    if controller == "computed_torque":
        out.update({ORACLE_KEYS[k]: v for k, v in sim.items() if k in ORACLE_KEYS})
    return out


class ExperimentError(Exception):
    """The experiment could not run to the end; says which node and why."""


def find_executable(exe: str) -> Path:
    """Resolve `exe` the way ros2run does: ament index prefix, then lib/<package>/<exe>."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
        path = Path(prefix) / "lib" / PACKAGE / exe
        if marker.is_file() and path.is_file() and os.access(path, os.X_OK):
            return path
    raise ExperimentError(f"executable {exe!r} of package {PACKAGE} not found on AMENT_PREFIX_PATH "
                          "(run ./scripts/run_experiment, which installs the package)")


def node_params(base_file: Path, node: str, overrides: dict[str, Any]) -> dict[str, Any]:
    data = yaml.safe_load(base_file.read_text()) or {}
    params: dict[str, Any] = {}
    for key, value in data.items():
        if key.rstrip("/").split("/")[-1] == node:
            params.update(value.get("ros__parameters", {}))
    params.update(overrides)
    return {f"/**/{node}": {"ros__parameters": params}}


@dataclass
class NodeProc:
    name: str
    proc: subprocess.Popen[bytes]
    log: Path
    stopped: bool = False

    def tail(self, lines: int = 8) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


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


def gains_file(gains: str) -> Path:
    if gains in GAINS:
        return config_dir() / GAINS[gains]
    path = Path(gains)
    if not path.is_file():
        raise ExperimentError(f"--gains: {gains!r} is neither paper, tuned nor a file")
    return path


def run_folder(spec: RunSpec) -> Path:
    if spec.out is not None:
        return spec.out
    import datetime as dt

    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")[:-4] + "Z"
    label = Path(spec.gains).stem if spec.gains not in GAINS else spec.gains
    return Path("runs") / f"{stamp}_{spec.scenario.name}_{spec.controller}_{label}"


class GraphWatcher:
    """An rclpy node of the runner: graph matching, progress, the recorder's counts."""

    def __init__(self, namespace: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        if not rclpy.ok():
            rclpy.init()
        self.rclpy = rclpy
        self.node = Node("experiment_runner", namespace=namespace)
        self.ns = namespace
        self.sim: dict[str, str] = {}
        self.recorder: dict[str, str] = {}
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._on_diag, qos)
        self.node.create_subscription(DiagnosticArray, "recorder_status", self._on_rec, qos)
        self.node.create_subscription(DiagnosticArray, "controller_status", self._on_diag, qos)
        # Only low-rate topics: each reader of a per-sample topic costs the loop's publishers.
        self.error = 0.0  # max |e1| over the arm joints, from the controller's status

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            if st.name == "qarm_sim: interface":
                self.sim = {kv.key: kv.value for kv in st.values}
            elif st.name == "ehgo_controller: loop":
                values = {kv.key: kv.value for kv in st.values}
                self.error = float(values.get("e1_max_abs_rad", "nan"))

    def _on_rec(self, msg: Any) -> None:
        for st in msg.status:
            self.recorder = {kv.key: kv.value for kv in st.values}
            self.recorder["_message"] = st.message

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                break
            self.rclpy.spin_once(self.node, timeout_sec=min(left, 0.05))

    def matched(self, controller: str = "ehgo") -> list[str]:
        """What is still unmatched in the graph (empty when ready)."""
        feed = "ground_truth" if controller == "computed_torque" else "joint_states"
        want = [
            ("joint_states", {"trajectory", "recorder"}, "sub"),
            ("ground_truth", {"recorder"}, "sub"),
            ("diagnostics", {"recorder"}, "sub"),
            (feed, {"ehgo_controller"}, "sub"),
            ("reference", {"ehgo_controller"}, "sub"),
            ("controller_state", {"ehgo_controller"}, "pub"),
            ("reference", {"trajectory"}, "pub"),
        ]
        missing = []
        for topic, nodes, kind in want:
            full = f"{self.ns}/{topic}"
            infos = (self.node.get_subscriptions_info_by_topic(full) if kind == "sub"
                     else self.node.get_publishers_info_by_topic(full))
            have = {i.node_name for i in infos}
            missing += [f"{n} on {topic}" for n in sorted(nodes - have)]
        for topic in (f"{self.ns}/joint_states", f"{self.ns}/ground_truth", f"{self.ns}/diagnostics", "/clock"):
            if int(self.recorder.get(f"matched:{topic}", "0")) < 1:
                missing.append(f"recorder matched to {topic}")
        for srv in ("pause",):
            if not any(name == f"{self.ns}/{srv}" for name, _ in self.node.get_service_names_and_types()):
                missing.append(f"service {srv}")
        return missing

    def unpause(self) -> None:
        from std_srvs.srv import SetBool

        cli = self.node.create_client(SetBool, "pause")
        if not cli.wait_for_service(timeout_sec=10.0):
            raise ExperimentError("qarm_sim's pause service did not appear")
        fut = cli.call_async(SetBool.Request(data=False))
        end = time.monotonic() + 10.0
        while not fut.done() and time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        if not fut.done():
            raise ExperimentError("qarm_sim did not answer the pause service")

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def isolate_env(env: dict[str, str]) -> dict[str, str]:
    """`env` with a private ROS_DOMAIN_ID (unless one is set) and localhost-only discovery."""
    env = dict(env)
    if "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ time.time_ns()).randint(110, 200))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def run_one(spec: RunSpec) -> tuple[Path, dict[str, Any]]:
    """Run one experiment; return its folder and metrics. Raises ExperimentError."""
    folder = run_folder(spec).resolve()
    (folder / "params").mkdir(parents=True, exist_ok=True)
    (folder / "logs").mkdir(parents=True, exist_ok=True)
    scen = spec.scenario
    cfg = config_dir()
    run_info = {
        "scenario": scen.name, "gains": spec.gains if spec.gains in GAINS else str(spec.gains),
        "controller": spec.controller, "clock": spec.clock, "duration_s": spec.duration,
        "layout": "composed" if spec.composed else "processes",
        "transient_s": scen.transient_s, "git_commit": git_commit(Path(__file__).resolve().parents[2]),
        "runner": " ".join(sys.argv),
    }
    sim_over = {**scen.sim, **spec.extra_sim, "clock_mode": spec.clock, "real_time_factor": spec.real_time_factor,
                "max_sim_time": spec.duration, "start_paused": True, "record": True, "record_dir": str(folder),
                "scenario": scen.name}
    if spec.controller == "position":
        sim_over["joint_modes"] = ["position"] * 4
    files = {
        "qarm_sim": node_params(cfg / "qarm_sim.yaml", "qarm_sim", sim_over),
        "ehgo_controller": node_params(gains_file(spec.gains), "ehgo_controller",
                                       {**scen.controller, **controller_overrides(spec.controller, sim_over),
                                        **spec.extra_controller, "wait_for_reference": True}),
        "trajectory": node_params(cfg / "trajectory.yaml", "trajectory", dict(scen.trajectory)),
    }
    env = isolate_env(os.environ.copy())
    env["QARM_EHGO_RUN_INFO"] = json.dumps(run_info)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    procs: list[NodeProc] = []
    watcher: GraphWatcher | None = None
    pfiles = {}
    for node, data in files.items():
        pfiles[node] = folder / "params" / f"{node}.yaml"
        pfiles[node].write_text(yaml.safe_dump(data, sort_keys=False))
    layout = {"closed_loop": list(files)} if spec.composed else {n: [n] for n in ("ehgo_controller", "trajectory",
                                                                                    "qarm_sim")}
    try:
        for exe, nodes in layout.items():
            log = folder / "logs" / f"{exe}.log"
            cmd = [str(find_executable(exe)), "--ros-args"]
            for node in nodes:
                cmd += ["--params-file", str(pfiles[node])]
            handle = open(log, "wb")  # noqa: SIM115 - owned by the child
            procs.append(NodeProc(exe, subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT, env=env), log))
        watcher = GraphWatcher("/qarm")
        _wait_graph(watcher, procs, spec.controller)
        watcher.unpause()
        started, cpu0 = time.monotonic(), cpu_by_node(procs)
        _wait_end(watcher, procs, spec)
        stepping = time.monotonic() - started
        cpu1 = cpu_by_node(procs)
        share = {k: (cpu1[k] - cpu0.get(k, 0.0)) / stepping for k in cpu1} if stepping > 0 else {}
        (folder / "cpu.json").write_text(json.dumps({"stepping_wall_s": stepping, "cpu_share": share}, indent=2))
        _wait_recorder(watcher, procs)
    finally:
        _stop(procs)
        if watcher is not None:
            watcher.close()
    for p in procs:
        if p.proc.returncode not in (0, -signal.SIGINT, None):
            # The run itself completed and its bag is finished; say so, but keep the results.
            sys.stderr.write(f"warning: node {p.name} did not stop cleanly on SIGINT "
                             f"(exit code {p.proc.returncode}); its log: {p.log}\n")
    from ehgo_control.experiment.analyze import analyze

    metrics = analyze(folder, figures=True, quiet=True)
    return folder, metrics


def _check_alive(procs: list[NodeProc]) -> None:
    for p in procs:
        code = p.proc.poll()
        if code is not None:
            raise ExperimentError(f"node {p.name} died (exit code {code}); last log lines ({p.log}):\n{p.tail()}")


def _wait_graph(watcher: GraphWatcher, procs: list[NodeProc], controller: str, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    missing = ["graph"]
    while time.monotonic() < end:
        _check_alive(procs)
        watcher.spin(0.1)
        missing = watcher.matched(controller)
        if not missing:
            return
    raise ExperimentError(f"the graph did not come up within {timeout:g} s; missing: {', '.join(missing)}")


def _wait_end(watcher: GraphWatcher, procs: list[NodeProc], spec: RunSpec) -> None:
    start = time.monotonic()
    last_print = 0.0
    while True:
        _check_alive(procs)
        watcher.spin(0.1)
        t = float(watcher.sim.get("sim_time", 0.0))
        wall = time.monotonic() - start
        if spec.progress and (time.monotonic() - last_print > 0.25):
            last_print = time.monotonic()
            rtf = t / wall if wall > 0 else 0.0
            late = watcher.sim.get("late_commands", "0")
            sys.stderr.write(f"\r  sim {t:6.2f}/{spec.duration:g} s  real-time x{rtf:5.2f}  "
                             f"|e1| {watcher.error * 1000:7.3f} mrad  late {late}   ")
            sys.stderr.flush()
        if t >= spec.duration - 1e-9:
            if spec.progress:
                sys.stderr.write("\n")
            return
        if wall > spec.timeout_s:
            raise ExperimentError(f"sim time stuck at {t:.3f} s after {wall:.0f} s of wall time")


def _wait_recorder(watcher: GraphWatcher, procs: list[NodeProc], timeout: float = 20.0) -> None:
    """Wait until the recorder holds every message the sim says it published."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        _check_alive(procs)
        watcher.spin(0.2)
        sim, rec = watcher.sim, watcher.recorder
        want = {"/qarm/joint_states": sim.get("published_joint_states"), "/clock": sim.get("published_/clock"),
                "/qarm/ground_truth": sim.get("published_ground_truth"),
                "/qarm/diagnostics": sim.get("published_diagnostics")}
        if rec and all(v is not None and rec.get(k) == v for k, v in want.items()):
            return
    sys.stderr.write("warning: the recorder's counts did not reach the sim's before the timeout\n")


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process `pid` so far, from /proc; None if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def cpu_by_node(procs: list[NodeProc]) -> dict[str, float]:
    """CPU seconds used so far by each node process, and by the recorder the sim started."""
    out: dict[str, float] = {}
    for p in procs:
        cpu = cpu_seconds(p.proc.pid)
        if cpu is not None:
            out[p.name] = cpu
        try:
            children = Path(f"/proc/{p.proc.pid}/task/{p.proc.pid}/children").read_text().split()
        except OSError:
            children = []
        for child in children:
            cpu = cpu_seconds(int(child))
            if cpu is not None:
                out[f"{p.name}/recorder"] = cpu
    return out


def _stop(procs: list[NodeProc], timeout: float = 20.0) -> None:
    for p in procs:
        if p.proc.poll() is None:
            p.proc.send_signal(signal.SIGINT)
    end = time.monotonic() + timeout
    for p in procs:
        try:
            p.proc.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.proc.kill()
            p.proc.wait()


def _print_result(folder: Path, metrics: dict[str, Any]) -> None:
    from ehgo_control.experiment.analyze import claims_table

    print(claims_table(metrics))
    bag = next(folder.glob("*.mcap"), folder)
    print(f"recording: {bag}")
    print(f"metrics:   {folder / 'metrics.json'}")
    print(f"figures:   {folder / 'figures'}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="run_experiment", description="Reproduce the paper's experiments on the twin.")
    ap.add_argument("--scenario", default="disturbance",
                    help="scenario name or YAML file (default disturbance; available: "
                    f"{', '.join(scenarios.available())})")
    ap.add_argument("--gains", default="tuned", help="paper, tuned or a params YAML file (default tuned)")
    ap.add_argument("--controller", default="ehgo", choices=CONTROLLERS,
                    help="ehgo (default) or a baseline: no_sigma, pid, computed_torque (oracle), position")
    ap.add_argument("--duration", type=float, default=None, help="sim seconds (default: the scenario's, 16)")
    ap.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep")
    ap.add_argument("--real-time-factor", type=float, default=1.0, help="wall clock only")
    ap.add_argument("--composed", action="store_true",
                    help="run sim, controller and trajectory in one process (closed_loop) instead of three")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/<UTC>_<scenario>_...)")
    ap.add_argument("--all", action="store_true", help="every scenario x gains, with a summary table")
    ap.add_argument("--scenarios", nargs="*", default=None, help="with --all: only these scenarios")
    ap.add_argument("--controllers", nargs="*", default=None, help="with --all: only these controllers")
    ap.add_argument("--update-readme", action="store_true", help="with --all: rewrite the README's results")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--recovery", action="store_true",
                    help="Theorem 1 (iii): sweep epsilon against the state-feedback reference (batch mode)")
    ap.add_argument("--alpha", type=float, default=10.0, help="with --recovery: alpha1 = alpha2")
    args = ap.parse_args(argv)
    try:
        if args.recovery:
            from ehgo_control.experiment import recovery

            rec_args = ["--alpha", str(args.alpha), "--duration", str(args.duration or 4.0)]
            return recovery.main(rec_args + (["--out", str(args.out)] if args.out else []))
        if args.all:
            from ehgo_control.experiment.matrix import run_matrix

            return run_matrix(args)
        scen = scenarios.load(args.scenario)
        spec = RunSpec(scen, args.gains, args.duration or scen.duration_s, args.clock, args.real_time_factor,
                       args.out, controller=args.controller, progress=not args.no_progress, composed=args.composed)
        print(f"run_experiment: {scen.name} ({scen.description}), {args.controller} with {args.gains} gains, "
              f"{spec.duration:g} s, {args.clock} clock{', composed' if args.composed else ''}")
        folder, metrics = run_one(spec)
        _print_result(folder, metrics)
        return 0
    except (ExperimentError, ScenarioError) as exc:
        print(f"run_experiment: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("run_experiment: interrupted; what was recorded is kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
