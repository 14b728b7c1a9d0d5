"""The real arm's safety rules, without ROS: what duty may reach the motors, given the latest reading.

As the trusted arm drivers do (ros2_control's soft joint limits, libfranka's reflexes):
- a duty bound `max_duty` (|v_k| <= max_duty, conservative by default, raised by the user);
- soft limits: within `zone_rad` of a joint's limit (Quanser's range less `margin_rad`), a duty that
  drives the joint further into the limit is zeroed; a duty that drives it out passes;
- a speed limit: a joint faster than `speed_limit` rad/s trips the torque off, latched until re-armed.
The sign convention (a positive duty drives the angle up) is an assumption, checked on the arm at
bring-up (docs/real_arm.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import JOINT_LOWER, JOINT_UPPER, N_ARM

Vec = NDArray[np.float64]
Mask = NDArray[np.bool_]


@dataclass(frozen=True)
class SafetyLimits:
    max_duty: float = 0.3
    speed_limit: float = 2.0  # rad/s; the servo's no-load speed at 12 V is 3.1 rad/s
    margin_rad: float = 0.05  # the soft limit is Quanser's range less this
    zone_rad: float = 0.15  # width of the zone before the soft limit in which duty into it is zeroed
    lower: tuple[float, ...] = JOINT_LOWER
    upper: tuple[float, ...] = JOINT_UPPER

    def __post_init__(self) -> None:
        problem = limits_problem(self.max_duty, self.speed_limit, self.margin_rad, self.zone_rad)
        if problem:
            raise ValueError(problem)

    def zone_edges(self) -> tuple[Vec, Vec]:
        """Below the first edge, duty < 0 is zeroed; above the second, duty > 0."""
        lo = np.asarray(self.lower) + self.margin_rad + self.zone_rad
        hi = np.asarray(self.upper) - self.margin_rad - self.zone_rad
        return lo, hi


def limits_problem(max_duty: float, speed_limit: float, margin_rad: float, zone_rad: float) -> str | None:
    """Why these safety values are refused (the reason names the parameter), or None."""
    if not (math.isfinite(max_duty) and 0.0 < max_duty <= 1.0):
        return f"max_duty must be within (0, 1], got {max_duty}"
    if not (math.isfinite(speed_limit) and speed_limit > 0.0):
        return f"speed_limit must be > 0 rad/s, got {speed_limit}"
    if not (math.isfinite(margin_rad) and 0.0 <= margin_rad <= 0.3):
        return f"limit_margin_rad must be within [0, 0.3], got {margin_rad}"
    if not (math.isfinite(zone_rad) and 0.0 <= zone_rad <= 0.5):
        return f"limit_zone_rad must be within [0, 0.5], got {zone_rad}"
    return None


@dataclass
class SafetyCounters:
    limit_zone_steps: list[int] = field(default_factory=lambda: [0] * N_ARM)  # per joint, duty zeroed
    max_duty_steps: list[int] = field(default_factory=lambda: [0] * N_ARM)  # per joint, duty cut to max_duty
    speed_trips: int = 0
    estops: int = 0


@dataclass
class Guarded:
    duty: Vec  # what may be written
    cut: Mask  # per joint: bounded by max_duty
    zoned: Mask  # per joint: zeroed in the limit zone
    too_fast: Mask  # per joint: over the speed limit

    @classmethod
    def off(cls) -> Guarded:
        """Zero duty, nothing cut, zoned or too fast (the torque off)."""
        no = np.zeros(N_ARM, dtype=bool)
        return cls(np.zeros(N_ARM), no, no, no)


def guard(limits: SafetyLimits, duty: Vec, q: Vec, qd: Vec) -> Guarded:
    """The duty that may reach the motors for a wanted `duty` at angles q and speeds qd."""
    bound = limits.max_duty
    safe = np.minimum(np.maximum(duty, -bound), bound)
    cut = safe != duty
    lo, hi = limits.zone_edges()
    zoned = ((q >= hi) & (safe > 0.0)) | ((q <= lo) & (safe < 0.0))
    safe = np.where(zoned, 0.0, safe)
    return Guarded(safe, cut, zoned, np.abs(qd) > limits.speed_limit)
