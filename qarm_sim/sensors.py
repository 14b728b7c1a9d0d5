"""Sensor models: the QArm's 12-bit joint encoders and the Dynamixel velocity reading."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import ENCODER_RESOLUTION, VELOCITY_UNIT

Vec = NDArray[np.float64]
# The speed reading's assumed form (ServoSpeed; not documented by ROBOTIS or Quanser, docs/design.md).
SPEED_FILTER_HZ = 20.0
SPEED_DELAY_STEPS = 1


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

    def noise(self, shape: tuple[int, ...]) -> Vec:
        """The next draw of the noise (rad) for angles of `shape`; zeros without noise (no draw)."""
        if self.noise_std > 0.0:
            return self._rng.normal(0.0, self.noise_std, size=shape)
        return np.zeros(shape)

    def read(self, angle: Vec) -> Vec:
        if self.noise_std > 0.0:
            angle = angle + self.noise(np.shape(angle))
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


class ServoSpeed:
    """The speed each joint reports, as the servo gives it (assumptions, docs/design.md).

    ROBOTIS documents the unit of Present Velocity (0.229 rev/min) but not how the servo computes
    it; Quanser reads it with the angles, once per control period. Modelled: the servo's own
    12-bit angle differenced over each period (what its encoder can tell), a first-order low-pass
    at `filter_hz` (discretised exactly: a = exp(-2 pi f T)), reported `delay_steps` periods late,
    in 0.229 rev/min units. filter_hz 0 takes the difference unfiltered. The servo's angle carries
    the encoder's noise (`noise_std`, as the reported angle's: the noise is the sensor's), drawn
    from a stream of its own seeded by `seed`, so the reported angles' draws are unchanged.
    """

    def __init__(self, n: int, period_s: float, filter_hz: float, delay_steps: int,
                 resolution: float = ENCODER_RESOLUTION, noise_std: float = 0.0, seed: int = 0) -> None:
        if not (math.isfinite(filter_hz) and filter_hz >= 0.0):
            raise ValueError(f"speed_filter_hz must be finite and >= 0, got {filter_hz}")
        if delay_steps < 0:
            raise ValueError(f"speed_delay_steps must be >= 0, got {delay_steps}")
        self.n, self.period_s, self.resolution = n, period_s, resolution
        self.filter_hz, self.delay_steps = filter_hz, delay_steps
        self.encoder = Encoder(noise_std, np.random.SeedSequence([seed, 1]).generate_state(1)[0].item(), resolution)
        self._a1 = self._pole(period_s)  # one period's, taken once: update runs every control period
        self.reset(np.zeros(n))

    def _pole(self, h: float) -> float:
        return math.exp(-2.0 * math.pi * self.filter_hz * h) if self.filter_hz > 0.0 else 0.0

    def reset(self, q: Vec) -> None:
        """At rest at `q`: the filter and the delay line hold zero speed."""
        self._angle = self.encoder.read(np.asarray(q, dtype=float))
        self._filtered = np.zeros(self.n)
        self._line: deque[Vec] = deque([np.zeros(self.n)] * self.delay_steps)
        self.value = np.zeros(self.n)

    def update(self, q: Vec, periods: int = 1) -> Vec:
        """The reading after `periods` control periods ending at true angles q."""
        h = periods * self.period_s
        angle = self.encoder.read(np.asarray(q, dtype=float))
        raw = (angle - self._angle) / h
        self._angle = angle
        a = self._a1 if periods == 1 else self._pole(h)
        self._filtered = a * self._filtered + (1.0 - a) * raw
        self._line.append(self._filtered.copy())
        self.value = dynamixel_velocity(self._line.popleft())
        return self.value
