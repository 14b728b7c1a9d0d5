"""Helpers for tests that run nodes in an rclpy executor in the test process."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from ehgo_control.testing.harness import Ros, as_parameters, config_values, ros_session
from qarm_ros.stamps import stamp_to_ns
from qarm_sim.node.sim_node import QArmSimNode


@contextmanager
def running(make_executor: Callable[[], Any]) -> Iterator[tuple[Any, Callable[[Node], Node]]]:
    """The plugin's ros_session, as (executor, add)."""
    with ros_session(make_executor) as ros:
        yield ros.executor, ros.add


def overrides(file: str | None, node: str, **extra: Any) -> list[Parameter]:
    """`node`'s parameters from a file of config/ (or none), with `extra` on top."""
    return as_parameters(config_values(file, node, **extra) if file else extra)


def spin_until(executor: Any, condition: Callable[[], bool], timeout: float = 30.0, what: str = "") -> None:
    Ros(executor).spin_until(condition, timeout, what)


def wait_matched(executor: Any, pub_or_sub: Any, count: int = 1, timeout: float = 20.0) -> None:
    Ros(executor).wait_matched(pub_or_sub, count, timeout)


class Probe(Node):
    def __init__(self, ns: str = "qarm") -> None:
        super().__init__("probe", namespace=ns)
        self.truth: dict[int, list[float]] = {}
        self.ref: dict[int, list[float]] = {}
        self.states: list[tuple[int, list[float]]] = []
        self.cmds: list[tuple[int, list[float]]] = []
        self.ctl_status: list[dict[str, str]] = []
        self.create_subscription(DiagnosticArray, "controller_status", self._status, 100)
        self.sub_truth = self.create_subscription(JointTrajectory, "ground_truth", self._truth, 100)
        self.create_subscription(JointTrajectory, "reference", self._ref, 100)
        self.sub_js = self.create_subscription(JointState, "joint_states", self._js, 100)
        self.sub_cmd = self.create_subscription(JointState, "joint_effort_cmd", self._cmd, 100)

    def _truth(self, m):
        self.truth[stamp_to_ns(m.header.stamp)] = list(m.points[0].positions)

    def _ref(self, m):  # a window: one reference per point
        for pt in m.points:
            self.ref[stamp_to_ns(m.header.stamp) + stamp_to_ns(pt.time_from_start)] = list(pt.positions)

    def _js(self, m):
        self.states.append((stamp_to_ns(m.header.stamp), list(m.position)))

    def _status(self, m):
        self.ctl_status += [{kv.key: kv.value for kv in st.values} for st in m.status]

    def _cmd(self, m):
        self.cmds.append((stamp_to_ns(m.header.stamp), list(m.effort)))


def closed_loop(ros, seconds=3.0, **sim_extra):
    executor, add = ros
    sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, max_sim_time=seconds,
                                    clock_mode="lockstep", **sim_extra)))
    add(EhgoControllerNode(overrides("ehgo_tuned.yaml", "ehgo_controller", wait_for_reference=True)))
    add(TrajectoryNode(overrides("trajectory.yaml", "trajectory")))
    probe = add(Probe())
    wait_matched(executor, sim.pub_js, 3)
    wait_matched(executor, probe.sub_truth, 1)
    spin_until(executor, lambda: sim.twin.time >= seconds - 1e-9, 120, "the sim to reach the end")
    if sim_extra.get("clock_mode", "lockstep") == "lockstep":  # the answer to the final state too
        spin_until(executor, lambda: any(s == sim.twin.time_ns for s, _ in probe.cmds[-3:]), 30, "the last command")
    return sim, probe


def wall_sim_and_commander(executor: Any, add: Callable[[Node], Node], **sim_params: Any) -> tuple[Any, Any]:
    """An unrecorded wall-clock sim and a joint_effort_cmd publisher (of a Probe) matched to it."""
    sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall", **sim_params)))
    probe = add(Probe())
    pub = probe.create_publisher(JointState, "joint_effort_cmd", 10)
    wait_matched(executor, pub, 1)
    return sim, pub
