"""Look up the reference for a sample time among recently received reference windows.

The trajectory node streams `trajectory_msgs/JointTrajectory` windows: header.stamp is
the time of points[0], and points[i] holds r1, r1_dot, r1_ddot at stamp + time_from_start.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.types import Reference

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class Window:
    stamp_ns: int
    offsets_ns: NDArray[np.int64]  # time_from_start of each point, increasing
    position: Vec  # (points, joints)
    velocity: Vec
    acceleration: Vec

    @property
    def end_ns(self) -> int:
        return self.stamp_ns + int(self.offsets_ns[-1])


def _ns(t: Any) -> int:
    """A builtin_interfaces Time or Duration in nanoseconds."""
    return int(getattr(t, "sec", 0)) * 1_000_000_000 + int(getattr(t, "nanosec", 0))


def window_from_msg(msg: Any, order: list[int]) -> Window:
    """A trajectory_msgs/JointTrajectory window as a Window, its joints in `order` (indices into joint_names)."""
    pts = msg.points
    offsets = np.array([_ns(p.time_from_start) for p in pts], dtype=np.int64)

    def field(name: str) -> Vec:
        arr = np.array([list(getattr(p, name)) or [0.0] * len(order) for p in pts], dtype=float)
        return arr[:, order]

    return Window(_ns(msg.header.stamp), offsets, field("positions"), field("velocities"), field("accelerations"))


class ReferenceBuffer:
    """The last few windows; `lookup(t)` interpolates linearly between points."""

    def __init__(self, keep: int = 8) -> None:
        self.windows: deque[Window] = deque(maxlen=keep)

    def add(self, window: Window) -> None:
        if self.windows and window.stamp_ns < self.windows[-1].stamp_ns:
            self.windows.clear()  # the reference restarted (sim reset)
        self.windows.append(window)

    @property
    def empty(self) -> bool:
        return not self.windows

    def starts_after(self, t_ns: int) -> bool:
        """No reference yet at t: every window begins later (or there is none)."""
        return all(w.stamp_ns > t_ns for w in self.windows)

    def covers(self, t_ns: int) -> bool:
        return any(w.stamp_ns <= t_ns <= w.end_ns for w in self.windows)

    def lookup(self, t_ns: int) -> Reference | None:
        """The reference at t from the newest window that covers t, else None."""
        for w in reversed(self.windows):
            if w.stamp_ns <= t_ns <= w.end_ns:
                rel = t_ns - w.stamp_ns
                i = int(np.searchsorted(w.offsets_ns, rel, side="right")) - 1
                if w.offsets_ns[i] == rel or i + 1 >= len(w.offsets_ns):
                    return Reference(w.position[i].copy(), w.velocity[i].copy(), w.acceleration[i].copy())
                a = (rel - w.offsets_ns[i]) / (w.offsets_ns[i + 1] - w.offsets_ns[i])
                return Reference(
                    (1 - a) * w.position[i] + a * w.position[i + 1],
                    (1 - a) * w.velocity[i] + a * w.velocity[i + 1],
                    (1 - a) * w.acceleration[i] + a * w.acceleration[i + 1],
                )
        return None

    def latest(self) -> Reference | None:
        """The last point of the newest window (a stale reference is held there)."""
        if not self.windows:
            return None
        w = self.windows[-1]
        return Reference(w.position[-1].copy(), w.velocity[-1] * 0.0, w.acceleration[-1] * 0.0)
