"""ROS 2 node `qarm_sim`: the arm's node (qarm_sim.node.arm_node) with the twin (qarm_sim.twin.QArmTwin)
as its backend: MuJoCo physics, PWM and position modes, lockstep or wall clock, reset, pause, step."""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.parameter import Parameter

from qarm_ros.errors import UserError
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_sim.disturbance import Disturbance
from qarm_sim.loop import ArmBackend
from qarm_sim.node.arm_node import ArmNode
from qarm_sim.settings import PARAMS, RESTART_ONLY, SimSettings, change_problem
from qarm_sim.twin import QArmTwin, TwinConfig

SUMMARY = "MuJoCo twin of the Quanser QArm with the hardware's topics (PWM and position modes)."


class QArmSimNode(ArmNode):
    PARAMS = PARAMS
    RESTART_ONLY = RESTART_ONLY

    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__("qarm_sim", overrides, namespace)
        s = self.settings
        self.get_logger().info(f"QArm twin up: {s.clock_mode} clock, {s.control_rate_hz:g} Hz, "
                               f"physics x{self.twin.config.substeps}, modes {self.twin.modes}")

    def make_backend(self, values: dict[str, Any], say: Any) -> tuple[SimSettings, ArmBackend]:
        try:
            self.twin = QArmTwin(TwinConfig.from_params(values))
            settings = SimSettings.from_params(values)
            self.twin.fault_action = settings.fault_action
            return settings, self.twin
        except ValueError as exc:
            raise UserError(f"qarm_sim: {exc}") from None

    def change_problem(self, merged: dict[str, Any]) -> str | None:
        return change_problem(merged)

    def apply_live(self, new: dict[str, Any], merged: dict[str, Any]) -> None:
        if any(k.startswith("disturbance_") for k in new):
            self.twin.config.disturbance = Disturbance.from_params(merged)
        if "xi" in new:
            self.twin.xi = np.asarray(new["xi"], dtype=float)
        if "fault_action" in new:
            self.twin.fault_action = str(new["fault_action"])


def main(argv: list[str] | None = None) -> int:
    return run_node("qarm_sim", SUMMARY, PARAMS, QArmSimNode, argv)


if __name__ == "__main__":
    exit_process(main())
