"""ROS 2 node `qarm_hil`: the arm's node (qarm_sim.node.arm_node) with the real arm behind it, over
Quanser's HIL board (qarm_sim.hil.backend.HILArm on card qarm_usb), or over the twin board
(`-p board:=twin`, qarm_sim.hil.twin_board) to run without the arm or Quanser's SDK.

The same topics, meanings, diagnostics and services as qarm_sim (qarm_ros.interface), but no
ground truth; wall clock only; reset, pause and step refused; the safety rules of
qarm_sim.hil.safety (max_duty, soft limit zones, speed limit), the watchdog, estop and rearm.
Every way out (SIGINT, SIGTERM, an exception) leaves the arm in its safe state (`fault_action`: by
default every joint held in position mode at its present angle) before the card closes.
"""

from __future__ import annotations

import json
import os
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.parameter import Parameter

from qarm_ros.errors import UserError
from qarm_ros.interface import HIL_ARM
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_sim.disturbance import Disturbance
from qarm_sim.hil.backend import HILArm
from qarm_sim.hil.board import BoardError, open_board, twin_board_factory
from qarm_sim.hil.settings import (
    NOT_APPLICABLE,
    PARAMS,
    RESTART_ONLY,
    SAFETY,
    BoardSettings,
    limits_of,
    start_problem,
)
from qarm_sim.hil.settings import change_problem as hil_change_problem
from qarm_sim.hil.supervisor import Supervised
from qarm_sim.loop import ArmBackend
from qarm_sim.node.arm_node import ArmNode
from qarm_sim.settings import SimSettings

SUMMARY = ("The real QArm over Quanser's HIL board (card qarm_usb; -p board:=twin for the twin board), with the "
           "twin's topics, PWM and position modes, and a real arm's safety: max_duty, limit zones, speed limit, "
           "watchdog, estop/rearm.")
KEEP_WRITES = 5
AFTER_CLOSE_S = 2.0  # how long the twin board's arm is watched after close (twin_board_log)
TWIN_LINGER_S = 10.0  # a twin board's supervisor holds a dead node's arm this long, then ends


class QArmHILNode(ArmNode):
    PARAMS = PARAMS
    RESTART_ONLY = RESTART_ONLY

    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__(HIL_ARM, overrides, namespace)
        s, b = self.settings, self.board
        self.get_logger().info(f"QArm on {b.board} {b.identifier!r}: wall clock, {s.control_rate_hz:g} Hz, modes "
                               f"{self.backend.modes}, max_duty {self.arm.limits.max_duty}; holding the present "
                               "angles until the first command")

    def make_backend(self, values: dict[str, Any], say: Any) -> tuple[SimSettings, ArmBackend]:
        problem = start_problem(values, os.environ)
        if problem:
            raise UserError(problem)
        self.board = b = BoardSettings.from_params(values)
        try:
            card, error, length = self._open(b)
        except (BoardError, ValueError) as exc:
            raise UserError(str(exc)) from None
        settings = SimSettings.from_params({**NOT_APPLICABLE, **values})
        try:
            self.arm = HILArm(card, error, length, b.board, [str(m) for m in values["joint_modes"]],
                              [float(v) for v in values["xi"]], Disturbance.from_params(values), limits_of(values),
                              settings.control_rate_hz, say, fault_action=settings.fault_action)
        except RuntimeError as exc:
            card.close()
            if self.supervised is not None:
                self.supervised.closed()
            raise UserError(str(exc)) from None
        if self.supervised is not None:
            self.arm.heartbeat = partial(self.supervised.beat, card)
        return settings, self.arm

    def _open(self, b: BoardSettings) -> tuple[Any, type[Exception], int]:
        """The card, and the supervisor that holds the arm if this node dies (`supervisor`)."""
        card, error, length = open_board(b.board, b.identifier, twin_board_factory(b.twin()))
        self.supervised: Supervised | None = None
        if b.supervisor:
            try:
                self.supervised = Supervised.start(b.board, b.identifier, b.twin(),
                                                   len(card.state()) if b.board == "twin" else 0,
                                                   Path(b.supervisor_log) if b.supervisor_log else None,
                                                   TWIN_LINGER_S if b.board == "twin" else 0.0)
            except BoardError:
                card.close()
                raise
            self.get_logger().info(f"the board's supervisor (pid {self.supervised.proc.pid}) holds the arm if this "
                                   f"node dies; its log: {self.supervised.log}")
        return card, error, length

    def waits_for_loop(self) -> bool:
        return self.board.start_on_loop

    def counters(self) -> dict[str, int]:
        s = self.arm.safety
        extra = {"speed_trips": s.speed_trips, "board_errors": self.arm.board_errors,
                 "skipped_periods": self.arm.skipped_periods,
                 **{f"limit_zone_steps_{k}": n for k, n in enumerate(s.limit_zone_steps)},
                 **{f"max_duty_steps_{k}": n for k, n in enumerate(s.max_duty_steps)}}
        return {**super().counters(), **extra}

    def change_problem(self, merged: dict[str, Any]) -> str | None:
        return hil_change_problem(merged)

    def apply_live(self, new: dict[str, Any], merged: dict[str, Any]) -> None:
        if any(k.startswith("disturbance_") for k in new):
            self.arm.disturbance = Disturbance.from_params(merged)
        if "xi" in new:
            self.arm.xi = np.asarray(new["xi"], dtype=float)
        if SAFETY & set(new):
            self.arm.limits = limits_of(merged)
        if "fault_action" in new:
            self.arm.fault_action = str(new["fault_action"])

    def close(self) -> None:
        try:
            super().close()
        finally:
            card = self.arm.card if hasattr(self, "arm") else None
            try:
                if card is not None and self.board.twin_board_log:
                    Path(self.board.twin_board_log).write_text(json.dumps(
                        {"writes": card.last_writes(KEEP_WRITES), "modes": card.modes(),
                         "moved_after_close_rad": card.motion_after_close(AFTER_CLOSE_S)}))
            finally:
                supervised = getattr(self, "supervised", None)
                if supervised is not None:
                    supervised.closed()


def main(argv: list[str] | None = None) -> int:
    return run_node(HIL_ARM, SUMMARY, PARAMS, QArmHILNode, argv)


if __name__ == "__main__":
    exit_process(main())
