"""What an arm backend (qarm_sim.loop.ArmBackend: the twin or the real arm) reports each control period."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]
NS_PER_S = 1_000_000_000


@dataclass
class Reading:
    """What the QArm reports: encoder angles, Dynamixel speed, motor current (Quanser's effort)."""

    position: Vec
    velocity: Vec
    current: Vec


@dataclass
class StepTruth:
    """Ground truth at the end t of a control period [t - T, t], stamped t.

    Position and velocity are the true state at t; the rest describes the period
    that ends at t, so everything is known when the state at t is published.
    """

    stamp_ns: int
    position: Vec  # q(t)
    velocity: Vec  # qd(t)
    acceleration: Vec  # (qd(t) - qd(t - T)) / T, the mean over the period
    torque: Vec  # mean motor torque applied over the period, N m
    duty: Vec  # duty actually applied over the period (after clipping)
    duty_clipped: NDArray[np.bool_]
    disturbance: Vec  # delta_k(t - T), in units of the control signal u
    current: Vec  # motor current at the end of the period, A
