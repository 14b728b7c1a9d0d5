"""External disturbance delta_k(t) added to the control signal of joint k (paper, III-B)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import N_ARM

Vec = NDArray[np.float64]


@dataclass
class Disturbance:
    """delta_k(t) = enabled_k * amplitude_k * sin(2 pi frequency_k t + phase_k), per joint.

    The paper's experiment is amplitude 1, frequency 0.75 Hz, phase 0 on joints 1-3.
    """

    amplitude: list[float] = field(default_factory=lambda: [0.0] * N_ARM)
    frequency: list[float] = field(default_factory=lambda: [0.75] * N_ARM)
    phase: list[float] = field(default_factory=lambda: [0.0] * N_ARM)
    enabled: list[bool] = field(default_factory=lambda: [False] * N_ARM)

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> Disturbance:
        """From the sim's disturbance_* parameter names; absent ones keep their defaults."""
        base = cls()

        def floats(name: str, default: list[float]) -> list[float]:
            return [float(v) for v in p.get(f"disturbance_{name}", default)]

        return cls(amplitude=floats("amplitude", base.amplitude), frequency=floats("frequency", base.frequency),
                   phase=floats("phase", base.phase),
                   enabled=[bool(v) for v in p.get("disturbance_enabled", base.enabled)])

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency", "phase", "enabled"):
            value = getattr(self, name)
            if len(value) != N_ARM:
                raise ValueError(f"disturbance.{name} needs {N_ARM} values, got {len(value)}")
            if name != "enabled" and not all(math.isfinite(float(v)) for v in value):
                raise ValueError(f"disturbance.{name} must be finite, got {value}")
        if any(f < 0.0 for f in self.frequency):
            raise ValueError(f"disturbance.frequency must be >= 0, got {self.frequency}")
        self._amp = np.asarray(self.amplitude, dtype=float) * np.asarray(self.enabled, dtype=float)
        self._omega = 2.0 * math.pi * np.asarray(self.frequency, dtype=float)
        self._phase = np.asarray(self.phase, dtype=float)
        self._active = bool(np.any(self._amp != 0.0))

    @property
    def active(self) -> bool:
        return self._active

    def coefficients(self) -> tuple[Vec, Vec, Vec]:
        """(enabled * amplitude, 2 pi frequency, phase): delta(t) = a * sin(w t + p), per joint."""
        return self._amp, self._omega, self._phase

    def __call__(self, t: float) -> Vec:
        if not self._active:
            return np.zeros(N_ARM)
        return self._amp * np.sin(self._omega * t + self._phase)
