"""Reference signals r_k1(t) with analytic r_k1_dot and r_k1_ddot (paper, section II-A).

The paper's task is the tool-point circle x = 0.4 + 0.1 sin(2 pi f t),
y = 0.2 + 0.1 cos(2 pi f t), f = 0.125 Hz (section III-A), mapped to joints through
the QArm's closed-form IK; velocities and accelerations go through the Jacobian and
its derivative: qd = J^-1 pd, qdd = J^-1 (pdd - Jdot qd).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.types import Angles, Reference
from qarm_sim import kinematics
from qarm_sim.kinematics import WorkspaceError
from qarm_sim.specs import ARM_JOINTS, JOINT_LOWER, JOINT_UPPER, N_ARM

Vec = NDArray[np.float64]


class JointReference(Protocol):
    def __call__(self, t: float) -> Reference: ...


@dataclass(frozen=True)
class CirclePath:
    """Tool-point circle in a horizontal plane; t in seconds from the path's start."""

    center_x: float = 0.4
    center_y: float = 0.2
    radius: float = 0.1
    frequency: float = 0.125
    height: float = 0.20

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        w = 2.0 * math.pi * self.frequency
        s, c = math.sin(w * t), math.cos(w * t)
        r = self.radius
        return (
            np.array([self.center_x + r * s, self.center_y + r * c, self.height]),
            np.array([r * w * c, -r * w * s, 0.0]),
            np.array([-r * w * w * s, -r * w * w * c, 0.0]),
        )

    @property
    def period(self) -> float:
        return 1.0 / self.frequency if self.frequency > 0 else 1.0


class CartesianReference:
    """Joint references for a tool-point path through IK, the Jacobian and its derivative.

    The IK branch is chosen once, closest to `seed`, and followed continuously.
    The wrist holds `wrist_angle` (it does not move the tool point).
    """

    def __init__(self, path: CirclePath, seed: Sequence[float], wrist_angle: float = 0.0, margin: float = 0.02):
        self.path = path
        self.wrist_angle = wrist_angle
        self._start_seed = np.asarray(seed[:3], dtype=float)
        self._seed = self._start_seed.copy()
        self._check_workspace(margin)

    def restart(self) -> None:
        """Track the IK branch afresh from the first seed (the workspace was checked once)."""
        self._seed = self._start_seed.copy()

    def _check_workspace(self, margin: float) -> None:
        seed = self._seed.copy()
        for t in np.linspace(0.0, self.path.period, 721):
            p, _, _ = self.path.at(float(t))
            try:
                q = kinematics.inverse(p, seed)
            except WorkspaceError as exc:
                raise WorkspaceError(f"circle at t = {t:.3f} s: {exc}") from None
            for k in range(3):
                if not JOINT_LOWER[k] + margin <= q[k] <= JOINT_UPPER[k] - margin:
                    raise WorkspaceError(
                        f"circle point ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m needs {ARM_JOINTS[k]} = "
                        f"{q[k]:.3f} rad, past its limit [{JOINT_LOWER[k]:.3f}, {JOINT_UPPER[k]:.3f}]"
                    )
            if abs(np.linalg.det(kinematics.jacobian(q))) < 1e-4:
                raise WorkspaceError(f"circle point ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m is at a singularity")
            seed = q
        if not JOINT_LOWER[3] <= self.wrist_angle <= JOINT_UPPER[3]:
            raise WorkspaceError(
                f"wrist_angle {self.wrist_angle} rad is past the wrist limit "
                f"[{JOINT_LOWER[3]:.3f}, {JOINT_UPPER[3]:.3f}]"
            )

    def __call__(self, t: float) -> Reference:
        p, pd, pdd = self.path.at(t)
        q = kinematics.inverse(p, self._seed)
        self._seed = q
        qd = kinematics.solve_jacobian(q, pd)
        qdd = kinematics.solve_jacobian(q, pdd - kinematics.jacobian_dot_qdot(q, qd))
        return Reference(
            np.array([q[0], q[1], q[2], self.wrist_angle]), np.array([qd[0], qd[1], qd[2], 0.0]),
            np.array([qdd[0], qdd[1], qdd[2], 0.0]),
        )


@dataclass(frozen=True)
class JointSinusoid:
    """r_k(t) = offset_k + amplitude_k sin(2 pi frequency_k t + phase_k), for tuning."""

    offset: Sequence[float]
    amplitude: Sequence[float]
    frequency: Sequence[float]
    phase: Sequence[float] = (0.0,) * N_ARM

    def __call__(self, t: float) -> Reference:
        w = 2.0 * np.pi * np.asarray(self.frequency, dtype=float)
        arg = w * t + np.asarray(self.phase, dtype=float)
        a = np.asarray(self.amplitude, dtype=float)
        return Reference(
            np.asarray(self.offset, dtype=float) + a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg)
        )


@dataclass(frozen=True)
class JointSteps:
    """Piecewise-constant joint targets: `targets[i]` from `times[i]` on, for tuning."""

    times: Sequence[float]
    targets: Sequence[Sequence[float]]

    def __call__(self, t: float) -> Reference:
        idx = max(0, int(np.searchsorted(np.asarray(self.times), t, side="right")) - 1)
        return Reference.hold(self.targets[idx])


def _quintic(tau: float) -> tuple[float, float, float]:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two derivatives, tau in [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2, t3 = tau * tau, tau * tau * tau
    return 10 * t3 - 15 * t3 * tau + 6 * t3 * t2, 30 * t2 - 60 * t3 + 30 * t3 * tau, 60 * tau - 180 * t2 + 120 * t3


class SmoothStart:
    """Blend from the pose q0 onto a moving reference: r = (1 - s) q0 + s r_path, s quintic.

    The duration is the shortest for which the blend's own velocity and acceleration
    stay within v_max and a_max (peak of the quintic: 1.875 D / T and 5.774 D / T^2,
    with D the largest distance to cover), unless one is given.
    """

    def __init__(
        self, target: JointReference, q0: Angles, v_max: float = 1.0, a_max: float = 1.5,
        duration: float = 0.0,
    ) -> None:
        if v_max <= 0.0 or a_max <= 0.0:
            raise ValueError(f"v_max and a_max must be > 0, got {v_max}, {a_max}")
        self.target = target
        self.q0 = np.asarray(q0, dtype=float)
        if duration <= 0.0:
            duration = 0.1
            for _ in range(4):
                dist = max(
                    float(np.max(np.abs(target(float(t)).position - self.q0)))
                    for t in np.linspace(0.0, duration, 25)
                )
                duration = max(0.1, 1.875 * dist / v_max, math.sqrt(5.774 * dist / a_max))
        self.duration = duration

    def __call__(self, t: float) -> Reference:
        ref = self.target(t)
        if t >= self.duration:
            return ref
        s, sd, sdd = _quintic(t / self.duration)
        sd /= self.duration
        sdd /= self.duration * self.duration
        diff = ref.position - self.q0
        return Reference(
            self.q0 + s * diff,
            sd * diff + s * ref.velocity,
            sdd * diff + 2.0 * sd * ref.velocity + s * ref.acceleration,
        )


class SampledReference:
    """A reference evaluated once at t_k = k period_ns * 1e-9 s, k < steps, then looked up.

    For sweeps that run many closed loops on one reference (batch mode): the IK is paid
    once. The grid's times are computed as batch mode computes them, so a lookup returns
    exactly what a call would. Times off the grid, or past it, go to the wrapped reference.
    """

    def __init__(self, target: JointReference, period_ns: int, steps: int) -> None:
        self.target = target
        self.period_ns = period_ns
        self.samples = [target((k * period_ns) * 1e-9) for k in range(steps)]

    def __call__(self, t: float) -> Reference:
        k = round(t * 1e9 / self.period_ns)
        if 0 <= k < len(self.samples) and (k * self.period_ns) * 1e-9 == t:
            return self.samples[k]
        return self.target(t)


def paper_circle(q0: Angles = (0.0, 0.0, 0.0, 0.0)) -> SmoothStart:
    """The paper's task (section III-A): the tool-point circle through IK from the IK branch of home,
    blended in from the pose q0 within the default speed and acceleration bounds."""
    return SmoothStart(CartesianReference(CirclePath(), [0.0, 0.0, 0.0]), q0)
