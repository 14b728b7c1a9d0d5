"""The test harness: the twin and a controller in an rclpy executor in the calling process.

`ros_session()` brings rclpy up with one executor; `closed_loop(ros, controller, ...)` runs a
scenario in lockstep around any controller node (a shipped one by name, or a user's Node
that speaks the sim's topics) and returns the samples with the metrics `analyze_run`
computes, through the same code (bag_reader.align_series, analyze.run_metrics) on the
messages held in memory. Waits are on conditions (matching, sim time), never on sleeps.
The pytest plugin (testing/plugin.py) exposes these as fixtures.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ehgo_control import scenarios
from ehgo_control.analysis.measure import measure
from ehgo_control.analysis.run import Run
from ehgo_control.control.controllers import MODES
from ehgo_control.control.gain_files import file_values, gains_path
from ehgo_control.experiment.run.runner import controller_overrides
from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from ehgo_control.recording.run_data import RefPoint, RunData, align_series
from qarm_ros import interface
from qarm_ros.files import config_file, params_file_values
from qarm_ros.interface import ARM_JOINTS, CONTROLLER_STATUS, SIM_STATUS
from qarm_ros.launch import close_nodes
from qarm_ros.qos import reliable_qos
from qarm_ros.services import set_paused
from qarm_ros.stamps import stamp_to_ns
from qarm_ros.topics import msg_class, publisher
from qarm_sim.node.sim_node import QArmSimNode
from qarm_sim.specs import N_ARM

NS = "qarm"


class Ros:
    """rclpy's executor with the nodes added to it; every wait spins it until a condition holds."""

    def __init__(self, executor: Any) -> None:
        self.executor = executor
        self.nodes: list[Node] = []

    def add(self, node: Node) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, condition: Callable[[], bool], timeout: float = 30.0, what: str = "") -> None:
        """Spin until `condition()` holds; fail naming `what` after `timeout` wall seconds."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what or condition}")
            self.executor.spin_once(timeout_sec=0.01)

    def wait_matched(self, pub_or_sub: Any, count: int = 1, timeout: float = 20.0) -> None:
        get = getattr(pub_or_sub, "get_subscription_count", None) or pub_or_sub.get_publisher_count
        self.spin_until(lambda: get() >= count, timeout, f"{count} match(es) on {pub_or_sub.topic_name}")

    def call(self, node: Node, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call the service `name` (relative to `node`'s namespace) and return its response."""
        client = node.create_client(srv_type, name)
        self.spin_until(client.service_is_ready, timeout, f"the {name} service")
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"the {name} service's answer")
        return future.result()

    def reset(self) -> None:
        """Every node added so far removed and destroyed (a fresh graph in the same process)."""
        for n in self.nodes:
            self.executor.remove_node(n)
        close_nodes(self.nodes)  # each node's own close() first: an arm's board is left held, its supervisor told
        self.nodes.clear()


@contextmanager
def ros_session(make_executor: Callable[[], Any] | None = None) -> Iterator[Ros]:
    """rclpy up with one executor (single-threaded by default); on exit every node added goes, then rclpy."""
    rclpy.init()
    ros = Ros((make_executor or SingleThreadedExecutor)())
    try:
        yield ros
    finally:
        ros.reset()
        ros.executor.shutdown()
        rclpy.try_shutdown()


def config_values(file: str | Path, node: str, **extra: Any) -> dict[str, Any]:
    """A params file's values for `node` (a name in config/ or a path), with `extra` on top."""
    return {**params_file_values(config_file(file), node), **extra}


def as_parameters(values: dict[str, Any]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def params(file: str | Path, node: str, **extra: Any) -> list[Parameter]:
    """`node`'s parameters from a params file (a name in config/ or a path), with `extra` on top."""
    return as_parameters(config_values(file, node, **extra))


class Samples(Node):
    """Holds every message of the loop's topics by stamp, as a bag would (what align_series reads), and
    in the order they came (`arrived`); the arm's diagnostics and the controller's status."""

    TOPICS: ClassVar[tuple[str, ...]] = ("joint_states", "ground_truth", "reference", "controller_state",
                                         "observer_state", "joint_effort_cmd")

    def __init__(self, namespace: str = NS) -> None:
        super().__init__("samples", namespace=namespace)
        self.series: dict[str, dict[int, Any]] = {}
        self.arrived: dict[str, list[tuple[int, Any]]] = {name: [] for name in self.TOPICS}
        self.counts: dict[str, int] = {}
        self.diagnostics: dict[str, str] = {}
        self.controller_status: list[dict[str, str]] = []
        qos = reliable_qos(1000)
        self.subs = {name: self.create_subscription(msg_class(interface.topic(name).type), name, self._keeper(name),
                                                    qos) for name in self.TOPICS}
        self.create_subscription(DiagnosticArray, "diagnostics", self._diag, qos)
        self.create_subscription(DiagnosticArray, "controller_status", self._diag, qos)

    def _keeper(self, name: str) -> Callable[[Any], None]:
        def keep(msg: Any) -> None:
            self.counts[name] = self.counts.get(name, 0) + 1
            stamp = stamp_to_ns(msg.header.stamp)
            self.arrived[name].append((stamp, msg))
            if name == "reference":  # a window: one reference per point, at its own time
                for at, pt in interface.window_points(msg):
                    self.series.setdefault(name, {})[at] = RefPoint(list(msg.joint_names), pt)
                return
            self.series.setdefault(name, {})[stamp] = msg
        return keep

    def _diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == SIM_STATUS:
                self.diagnostics = {kv.key: kv.value for kv in st.values}
            elif st.name == CONTROLLER_STATUS:
                self.controller_status.append({kv.key: kv.value for kv in st.values})

    def commands(self) -> tuple[np.ndarray, np.ndarray]:
        """(stamps in ns, u) of every joint_effort_cmd received, in stamp order."""
        cmds = self.series.get("joint_effort_cmd", {})
        stamps = sorted(cmds)
        return np.array(stamps, dtype=np.int64), np.array([list(cmds[s].effort) for s in stamps], dtype=float)


@dataclass
class LoopResult:
    """A finished closed loop: the aligned samples (RunData), analyze_run's metrics, the nodes."""

    run: RunData
    metrics: dict[str, Any]
    sim: Any
    samples: Samples
    controller: Node


def controller_node(controller: str, gains: str, sim: dict[str, Any], namespace: str = NS,
                    **params: Any) -> Node:
    """A shipped controller node by mode name, with a gain set (paper, tuned, robust or a file)."""
    if controller not in MODES:
        raise ValueError(f"controller must be a Node or one of {MODES}, got {controller!r}")
    values = {**file_values(gains_path(gains)), **controller_overrides(controller, sim), "wait_for_reference": True}
    values.update(params)
    return EhgoControllerNode(as_parameters(values), namespace=namespace)


def closed_loop(ros: Ros, controller: str | Node | Callable[[], Node] = "ehgo", scenario: str = "nominal",
                gains: str = "tuned", seconds: float = 2.0, namespace: str = NS,
                sim_params: dict[str, Any] | None = None, trajectory_params: dict[str, Any] | None = None,
                timeout: float = 300.0) -> LoopResult:
    """Run `seconds` of sim time of `scenario` in lockstep around `controller`; samples and metrics.

    `controller` is a shipped mode name ("ehgo", "pid", ...; with `gains`), a Node of the
    user's (publishing joint_effort_cmd in `namespace`), or a callable that builds one once
    rclpy is up.
    """
    scen = scenarios.load(scenario)
    sim_values = config_values("qarm_sim.yaml", "qarm_sim", **scen.sim, clock_mode="lockstep", record=False,
                               max_sim_time=float(seconds), start_paused=True, scenario=scen.name,
                               **(sim_params or {}))
    samples = ros.add(Samples(namespace))
    sim = ros.add(QArmSimNode(as_parameters(sim_values), namespace=namespace))
    if isinstance(controller, str):
        ctl = ros.add(controller_node(controller, gains, dict(scen.sim), namespace))
    else:
        ctl = ros.add(controller if isinstance(controller, Node) else controller())
    traj_values = config_values("trajectory.yaml", "trajectory", **scen.trajectory, **(trajectory_params or {}))
    ros.add(TrajectoryNode(as_parameters(traj_values), namespace=namespace))
    # What answers each state: the shipped controllers' controller_state (every mode), a user's commands.
    answer = "controller_state" if isinstance(controller, str) else "joint_effort_cmd"
    ros.wait_matched(sim.outbox.pubs["joint_states"], 3)  # the controller, the trajectory and the samples
    ros.wait_matched(samples.subs[answer], 1)
    ros.wait_matched(samples.subs["ground_truth"], 1)
    _unpause(ros, namespace)
    ros.spin_until(lambda: sim.loop.time >= seconds - 1e-9, timeout, f"the sim to reach {seconds} s")
    # The last state and its command have arrived (a bag of the same run holds them too).
    last = sim.loop.time_ns
    ros.spin_until(lambda: all(last in samples.series.get(t, {}) for t in ("ground_truth", answer)),
                   30.0, "the last state's ground truth and answer")
    run = loop_run(samples, sim, ctl, scen.name, gains if isinstance(controller, str) else "own",
                   controller if isinstance(controller, str) else type(ctl).__name__)
    return LoopResult(run, measure(Run.of(run)).values, sim, samples, ctl)


def _unpause(ros: Ros, namespace: str) -> None:
    set_paused(ros.add(Node("loop_starter", namespace=namespace)), ros.spin_until, paused=False)


def loop_run(samples: Samples, sim: Any, controller: Node, scenario: str, gains: str, mode: str) -> RunData:
    """The samples as analyze_run's RunData, with the parameters a bag would carry."""
    params = {node.get_fully_qualified_name(): {k: p.value for k, p in cast(
        "dict[str, Parameter]", node.get_parameters_by_prefix("")).items()} for node in (sim, controller)}
    run_info = {"scenario": scenario, "gains": gains, "controller": mode}
    counts = {f"/{samples.get_namespace().strip('/')}/{k}": v for k, v in samples.counts.items()}
    return align_series(Path(f"<memory:{scenario}>"), samples.series, counts, run_info, params,
                        samples.diagnostics)


def inject_disturbance(ros: Ros, amplitude: list[float], frequency: list[float] | None = None,
                       phase: list[float] | None = None, namespace: str = NS) -> None:
    """Send a disturbance_cmd to the sim (delta_k = amplitude sin(2 pi frequency t + phase), per joint)."""
    node = ros.add(Node("disturber", namespace=namespace))
    pub = publisher(node, "disturbance_cmd")
    ros.wait_matched(pub, 1)
    msg = JointState(name=list(ARM_JOINTS))
    interface.encode(interface.topic("disturbance_cmd"), msg, {
        "amplitude": [float(a) for a in amplitude], "frequency": [float(f) for f in (frequency or [0.75] * N_ARM)],
        "phase": [float(p) for p in (phase or [0.0] * N_ARM)]})
    pub.publish(msg)
