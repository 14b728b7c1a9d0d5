"""The types every controller shares: the reference at an instant, one sample's output, the protocol."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]
Angles = Sequence[float] | NDArray[np.float64]  # one value per joint


@dataclass(frozen=True)
class Reference:
    """Joint references r_k1 and their analytic derivatives r_k1_dot, r_k1_ddot at one instant (section II-A)."""

    position: Vec
    velocity: Vec
    acceleration: Vec

    @classmethod
    def hold(cls, position: Angles) -> Reference:
        p = np.asarray(position, dtype=float)
        return cls(p.copy(), np.zeros_like(p), np.zeros_like(p))


@dataclass(frozen=True)
class ControlStep:
    """Everything one sample produced, per joint."""

    stamp_ns: int
    u: Vec  # sent, after eq. (19)
    u_raw: Vec  # Gamma_k of eq. (11) before saturation
    e1: Vec
    e2: Vec
    eta1: Vec
    eta2: Vec
    sigma: Vec
    restarted: bool  # the observer was (re)initialised at this sample


class Controller(Protocol):
    """One sample: the measured angles y (rad) stamped stamp_ns and the reference -> the command u."""

    def step(self, stamp_ns: int, y: Angles, ref: Reference) -> ControlStep: ...


class SpeedController(Protocol):
    """A controller that also takes the servos' speed reading (rad/s per joint, NaN where absent): it says
    so by `uses_speed`, and batch mode and the controller node then pass `speed` to its step()."""

    uses_speed: bool

    def step(self, stamp_ns: int, y: Angles, ref: Reference, speed: Angles | None = None) -> ControlStep: ...


class Tunable(Controller, Protocol):
    """A shipped controller: it also takes changed gains, from flat `<joint>.<gain>` values (GainError if bad)."""

    def update_gains(self, values: Mapping[str, Any], names: Sequence[str]) -> None: ...
