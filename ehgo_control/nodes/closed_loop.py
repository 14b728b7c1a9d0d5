"""`ros2 run qarm_ehgo closed_loop`: qarm_sim, ehgo_controller and trajectory in one process.

The same three nodes as their own executables, composed in one executor (rclpy's
EventsExecutor by default, see qarm_ros.executors.make_executor), so a state, its
command and the next reference cross no process boundary. Each node reads its own
section of the params files (`/**/qarm_sim`, `/**/ehgo_controller`, `/**/trajectory`),
so the files of the separate executables are passed unchanged. The sim still starts
its recorder as a child process when `record` is true.
"""

from __future__ import annotations

from typing import Any

from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from qarm_ros.launch import close_nodes, exit_process, run_node
from qarm_sim.node.sim_node import QArmSimNode

SUMMARY = (
    "qarm_sim, ehgo_controller and trajectory composed in one process and one executor.\n"
    "Pass each node's params file (config/qarm_sim.yaml, config/ehgo_tuned.yaml, config/trajectory.yaml);\n"
    "`ros2 run qarm_ehgo <node> --help` lists each node's parameters."
)


def make_nodes() -> list[Any]:
    nodes: list[Any] = []
    try:
        for cls in (QArmSimNode, EhgoControllerNode, TrajectoryNode):
            nodes.append(cls())
    except BaseException:
        close_nodes(nodes)
        raise
    return nodes


def main(argv: list[str] | None = None) -> int:
    return run_node("closed_loop", SUMMARY, {}, make_nodes, argv)


if __name__ == "__main__":
    exit_process(main())
