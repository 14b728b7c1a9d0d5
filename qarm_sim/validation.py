"""Validation of the sim's inputs, free of rclpy: what a command message means, or why not.

Each function takes the message's fields and returns the value the twin is given, or
raises `CommandRejected` with the counter it is filed under (`kind`) and a one-line
reason. `Watchdog` is the PWM torque-off rule: no valid command for a timeout of sim time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import ARM_JOINTS, JOINT_LOWER, JOINT_UPPER, N_ARM

GRIPPER_CLOSED_RAD = math.radians(175.0)
DISTURBANCE_KEYS = ("disturbance_amplitude", "disturbance_frequency", "disturbance_phase")


def finite_list(values: Sequence[float], n: int, name: str) -> str | None:
    """Reason a list parameter is bad, or None."""
    if len(values) != n:
        return f"{name} needs {n} values, got {len(values)}"
    if not all(math.isfinite(float(v)) for v in values):
        return f"{name} must be finite, got {list(values)}"
    return None


class CommandRejected(ValueError):
    """A command that is not applied: `kind` names its counter, the message says why."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def effort_command(names: Sequence[str], efforts: Sequence[float], pwm: NDArray[np.bool_]) -> NDArray[np.float64]:
    """u per arm joint from a joint_effort_cmd (by name); 0 for joints not in PWM mode."""
    if len(efforts) != len(names):
        raise CommandRejected("bad_length", f"joint_effort_cmd: {len(names)} names but {len(efforts)} efforts")
    if not all(math.isfinite(v) for v in efforts):
        raise CommandRejected("not_finite", f"joint_effort_cmd: non-finite effort {list(efforts)}")
    u = np.full(N_ARM, np.nan)
    for name, value in zip(names, efforts, strict=True):
        if name not in ARM_JOINTS:
            raise CommandRejected("unknown_joint", f"joint_effort_cmd: unknown joint {name!r}")
        u[ARM_JOINTS.index(name)] = value
    if np.isnan(u[pwm]).any():
        missing = [j for j, m, v in zip(ARM_JOINTS, pwm, u, strict=True) if m and math.isnan(v)]
        raise CommandRejected("missing_joint", f"joint_effort_cmd: no value for {missing}")
    return np.where(pwm, u, 0.0)


def position_command(data: Sequence[float]) -> tuple[NDArray[np.float64], bool]:
    """The position goal of a joint_position_cmd, clipped to the joint limits, and whether it was."""
    reason = finite_list(data, N_ARM, "joint_position_cmd")
    if reason:
        raise CommandRejected("bad_position_cmd", reason)
    goal = np.clip(np.asarray(data, dtype=float), JOINT_LOWER, JOINT_UPPER)
    return goal, not np.array_equal(goal, np.asarray(data))


def gripper_goal(value: float) -> float:
    """gripper_cmd 0 (open) .. 1 (closed) as the gripper's angle goal (rad)."""
    if not math.isfinite(value):
        raise CommandRejected("bad_gripper_cmd", f"gripper_cmd: {value}")
    return min(1.0, max(0.0, value)) * GRIPPER_CLOSED_RAD


def led_rgb(data: Sequence[float]) -> list[float]:
    reason = finite_list(data, 3, "led_cmd")
    if reason:
        raise CommandRejected("bad_led_cmd", reason)
    return [min(1.0, max(0.0, v)) for v in data]


def disturbance_update(
    current: dict[str, list[Any]], names: Sequence[str], amplitude: Sequence[float],
    frequency: Sequence[float], phase: Sequence[float],
) -> dict[str, list[Any]]:
    """The disturbance parameters after a disturbance_cmd: each named joint's values, enabled."""
    lists = {k: [float(x) for x in current[k]] for k in DISTURBANCE_KEYS}
    enabled = [bool(v) for v in current["disturbance_enabled"]]
    for i, name in enumerate(names):
        if name not in ARM_JOINTS:
            raise CommandRejected("unknown_joint", f"disturbance_cmd: unknown joint {name!r}")
        k = ARM_JOINTS.index(name)
        for key, arr in zip(DISTURBANCE_KEYS, (amplitude, frequency, phase), strict=True):
            if i < len(arr):
                lists[key][k] = float(arr[i])
        enabled[k] = True
    return {**lists, "disturbance_enabled": enabled}


class Watchdog:
    """PWM safety: no valid command for `timeout_ns` of sim time turns the torque off."""

    def __init__(self) -> None:
        self.last_valid_ns = 0
        self.tripped = False  # set by whoever acts on the expiry; a valid command clears it

    def fed(self, now_ns: int) -> None:
        self.last_valid_ns = now_ns
        self.tripped = False

    def expired(self, now_ns: int, timeout_ns: int) -> bool:
        return now_ns - self.last_valid_ns > timeout_ns
