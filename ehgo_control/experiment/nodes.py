"""The node processes of one run, and the runner's view of their ROS graph.

`NodeProc` is one started executable with its log; `GraphWatcher` is the runner's own
rclpy node (graph matching, the sim's and the recorder's counters, progress); the
`wait_*` functions are the phases of a run: graph up, sim time at its end, bag complete.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qarm_sim.ros_common import package_executable


class ExperimentError(Exception):
    """The experiment could not run to the end; says which node and why."""


def find_executable(exe: str) -> Path:
    """`exe` of this package, found as ros2run finds it (see ros_common.package_executable)."""
    path = package_executable(exe)
    if path is None:
        raise ExperimentError(f"executable {exe!r} of package qarm_ehgo not found on AMENT_PREFIX_PATH "
                              "(run ./scripts/run_experiment, which installs the package)")
    return path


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


def isolate_env(env: dict[str, str]) -> dict[str, str]:
    """`env` with a private ROS_DOMAIN_ID (unless one is set) and localhost-only discovery."""
    env = dict(env)
    if "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ time.time_ns()).randint(110, 200))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


class GraphWatcher:
    """An rclpy node of the runner: graph matching, progress, the recorder's counts."""

    def __init__(self, namespace: str, publish_clock: bool = True) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        if not rclpy.ok():
            rclpy.init()
        self.rclpy = rclpy
        self.node = Node("experiment_runner", namespace=namespace)
        self.ns = namespace
        self.publish_clock = publish_clock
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

    def recorded_topics(self) -> list[str]:
        """The sim's topics the recorder must hold every message of (/clock unless the sim keeps it off)."""
        topics = [f"{self.ns}/{t}" for t in ("joint_states", "ground_truth", "pwm_duty", "diagnostics")]
        return topics + (["/clock"] if self.publish_clock else [])

    def matched(self, controller: str = "ehgo", own: bool = False) -> list[str]:
        """What is still unmatched in the graph (empty when ready).

        `own`: the controller is the user's, of any node name; it must read joint_states and
        publish joint_effort_cmd.
        """
        feed = "ground_truth" if controller == "computed_torque" else "joint_states"
        want = [
            ("joint_states", {"trajectory", "recorder"}, "sub"),
            ("ground_truth", {"recorder"}, "sub"),
            ("diagnostics", {"recorder"}, "sub"),
            ("reference", {"trajectory"}, "pub"),
        ]
        if not own:
            want += [(feed, {"ehgo_controller"}, "sub"), ("reference", {"ehgo_controller"}, "sub"),
                     ("controller_state", {"ehgo_controller"}, "pub")]
        missing = []
        if own:
            known = {"trajectory", "recorder", "qarm_sim", self.node.get_name()}
            readers = {i.node_name for i in self.node.get_subscriptions_info_by_topic(f"{self.ns}/joint_states")}
            if not readers - known:
                missing.append("your controller on joint_states")
            if not self.node.get_publishers_info_by_topic(f"{self.ns}/joint_effort_cmd"):
                missing.append("your controller publishing joint_effort_cmd")
        for topic, nodes, kind in want:
            full = f"{self.ns}/{topic}"
            infos = (self.node.get_subscriptions_info_by_topic(full) if kind == "sub"
                     else self.node.get_publishers_info_by_topic(full))
            have = {i.node_name for i in infos}
            missing += [f"{n} on {topic}" for n in sorted(nodes - have)]
        loop = ["reference", "joint_effort_cmd"] if own else (
            ["reference", "controller_state", "observer_state"]
            + (["joint_position_cmd"] if controller == "position" else ["joint_effort_cmd"]))
        for topic in self.recorded_topics() + [f"{self.ns}/{t}" for t in loop]:
            if int(self.recorder.get(f"matched:{topic}", "0")) < 1:  # else its first messages go unrecorded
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


def check_alive(procs: list[NodeProc]) -> None:
    for p in procs:
        code = p.proc.poll()
        if code is not None:
            raise ExperimentError(f"node {p.name} died (exit code {code}); last log lines ({p.log}):\n{p.tail()}")


def wait_graph(watcher: GraphWatcher, procs: list[NodeProc], controller: str, timeout: float = 60.0,
               own: bool = False) -> None:
    end = time.monotonic() + timeout
    missing = ["graph"]
    while time.monotonic() < end:
        check_alive(procs)
        watcher.spin(0.1)
        missing = watcher.matched(controller, own)
        if not missing:
            return
    raise ExperimentError(f"the graph did not come up within {timeout:g} s; missing: {', '.join(missing)}")


def wait_end(watcher: GraphWatcher, procs: list[NodeProc], duration: float, progress: bool, timeout_s: float) -> None:
    start = time.monotonic()
    last_print = 0.0
    while True:
        check_alive(procs)
        watcher.spin(0.1)
        t = float(watcher.sim.get("sim_time", 0.0))
        wall = time.monotonic() - start
        if progress and (time.monotonic() - last_print > 0.25):
            last_print = time.monotonic()
            rtf = t / wall if wall > 0 else 0.0
            late = watcher.sim.get("late_commands", "0")
            sys.stderr.write(f"\r  sim {t:6.2f}/{duration:g} s  real-time x{rtf:5.2f}  "
                             f"|e1| {watcher.error * 1000:7.3f} mrad  late {late}   ")
            sys.stderr.flush()
        if t >= duration - 1e-9:
            if progress:
                sys.stderr.write("\n")
            return
        if wall > timeout_s:
            raise ExperimentError(f"sim time stuck at {t:.3f} s after {wall:.0f} s of wall time")


def wait_first_answer(watcher: GraphWatcher, topic: str, timeout: float = 10.0) -> None:
    """Before the clock starts: wait until the recorder holds the controller's answer to the state
    at t = 0 (the sim publishes that state again when it un-pauses; answered both times, the bag
    has one command per state whatever the start-up order). A controller that answers only
    once time runs is not waited for beyond `timeout`."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and int(watcher.recorder.get(f"{watcher.ns}/{topic}", "0")) < 1:
        watcher.spin(0.1)


def wait_recorder(watcher: GraphWatcher, procs: list[NodeProc], timeout: float = 20.0) -> None:
    """Wait until the recorder holds every message the sim says it published."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        check_alive(procs)
        watcher.spin(0.2)
        sim, rec = watcher.sim, watcher.recorder
        # Every topic the sim counts: /clock by its full name, its own topics by their relative names.
        want = {(k[len("published_"):] if k == "published_/clock" else f"{watcher.ns}/{k[len('published_'):]}"): v
                for k, v in sim.items() if k.startswith("published_")}
        if rec and want and all(int(rec.get(t, 0)) == int(n) for t, n in want.items()):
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


def stop(procs: list[NodeProc], timeout: float = 20.0) -> None:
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
