"""Sensor models: the QArm's 12-bit joint encoders and the Dynamixel velocity reading."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import ENCODER_RESOLUTION, VELOCITY_UNIT

Vec = NDArray[np.float64]


class Encoder:
    """Angle quantised to 4096 counts per revolution, with optional Gaussian noise.

    The noise (std in rad, before quantisation) comes from a generator seeded with
    `seed`, so a run is repeatable.
    """

    def __init__(self, noise_std: float = 0.0, seed: int = 0, resolution: float = ENCODER_RESOLUTION) -> None:
        if noise_std < 0.0:
            raise ValueError(f"encoder noise_std must be >= 0, got {noise_std}")
        self.noise_std = noise_std
        self.resolution = resolution
        self._rng = np.random.default_rng(seed)

    def read(self, angle: Vec) -> Vec:
        if self.noise_std > 0.0:
            angle = angle + self._rng.normal(0.0, self.noise_std, size=angle.shape)
        return quantise(angle, self.resolution)


def quantise(angle: Vec, resolution: float | Vec) -> Vec:
    """`angle` in whole counts of `resolution` rad; a resolution <= 0 reads the exact angle.

    `resolution` may be an array that broadcasts against `angle` (one per run of a sweep).
    """
    if np.ndim(resolution) == 0:
        if float(resolution) <= 0.0:
            return np.asarray(angle, dtype=float).copy()
        return np.round(angle / resolution) * resolution
    exact = np.asarray(resolution) <= 0.0
    step = np.where(exact, 1.0, resolution)
    return np.where(exact, angle, np.round(angle / step) * step)


def dynamixel_velocity(omega: Vec) -> Vec:
    """Present-velocity register value in rad/s (units of 0.229 rev/min)."""
    return np.round(omega / VELOCITY_UNIT) * VELOCITY_UNIT
