"""QArm forward, inverse and differential kinematics of the tool point (FK, IK, DK notes).

Angles are the measured joint angles phi (encoders read 0 at home). Only the first
three joints move the tool point; the wrist rolls about the forearm axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import DH_OFFSET, JOINT_LOWER, JOINT_UPPER, LAMBDA1, LAMBDA2, LAMBDA3

Vec = NDArray[np.float64]
Angles = Sequence[float] | NDArray[np.float64]


class WorkspaceError(ValueError):
    """A tool point that no joint configuration within the limits reaches."""


def _dh(phi: Angles) -> tuple[float, float, float]:
    return phi[0] + DH_OFFSET[0], phi[1] + DH_OFFSET[1], phi[2] + DH_OFFSET[2]


def forward(phi: Angles) -> Vec:
    """Tool position (x, y, z) in m from joint angles (Quanser's FK formula)."""
    t1, t2, t3 = _dh(phi)
    rho = LAMBDA2 * math.cos(t2) - LAMBDA3 * math.sin(t2 + t3)
    return np.array(
        [
            math.cos(t1) * rho,
            math.sin(t1) * rho,
            LAMBDA1 - LAMBDA2 * math.sin(t2) - LAMBDA3 * math.cos(t2 + t3),
        ]
    )


def tool_points(q: NDArray[np.float64]) -> Vec:
    """forward of each row of joint angles, vectorised: (n, >= 3) -> (n, 3)."""
    q = np.asarray(q, dtype=float)
    t1, t2, t3 = (q[:, i] + DH_OFFSET[i] for i in range(3))
    rho = LAMBDA2 * np.cos(t2) - LAMBDA3 * np.sin(t2 + t3)
    return np.stack([np.cos(t1) * rho, np.sin(t1) * rho,
                     LAMBDA1 - LAMBDA2 * np.sin(t2) - LAMBDA3 * np.cos(t2 + t3)], axis=1)


def _partials(phi: Angles) -> tuple[float, ...]:
    t1, t2, t3 = _dh(phi)
    s1, c1 = math.sin(t1), math.cos(t1)
    s2, c2 = math.sin(t2), math.cos(t2)
    s23, c23 = math.sin(t2 + t3), math.cos(t2 + t3)
    rho = LAMBDA2 * c2 - LAMBDA3 * s23
    rho2 = -LAMBDA2 * s2 - LAMBDA3 * c23
    rho3 = -LAMBDA3 * c23
    return s1, c1, s2, c2, s23, c23, rho, rho2, rho3


def jacobian(phi: Angles) -> Vec:
    """3x3 Jacobian d(x, y, z)/d(phi1, phi2, phi3) (DK notes)."""
    s1, c1, _s2, c2, s23, _c23, rho, rho2, rho3 = _partials(phi)
    z2 = -LAMBDA2 * c2 + LAMBDA3 * s23
    z3 = LAMBDA3 * s23
    return np.array(
        [
            [-s1 * rho, c1 * rho2, c1 * rho3],
            [c1 * rho, s1 * rho2, s1 * rho3],
            [0.0, z2, z3],
        ]
    )


def jacobian_dot_qdot(phi: Angles, phid: Angles) -> Vec:
    """The term J_dot(phi, phid) phid of x_ddot = J phi_ddot + J_dot phid, analytically."""
    s1, c1, s2, c2, s23, c23, rho, rho2, rho3 = _partials(phi)
    rho22 = -LAMBDA2 * c2 + LAMBDA3 * s23
    rho23 = LAMBDA3 * s23
    z22 = LAMBDA2 * s2 + LAMBDA3 * c23
    z23 = LAMBDA3 * c23
    w1, w2, w3 = phid[0], phid[1], phid[2]
    # Quadratic form of rho's Hessian in (w2, w3); rho33 = rho23 and z33 = z23.
    rho_q = rho22 * w2 * w2 + 2.0 * rho23 * w2 * w3 + rho23 * w3 * w3
    rho_d = rho2 * w2 + rho3 * w3
    return np.array(
        [
            -c1 * rho * w1 * w1 - 2.0 * s1 * rho_d * w1 + c1 * rho_q,
            -s1 * rho * w1 * w1 + 2.0 * c1 * rho_d * w1 + s1 * rho_q,
            z22 * w2 * w2 + 2.0 * z23 * w2 * w3 + z23 * w3 * w3,
        ]
    )


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def within_limits(phi: Angles, margin: float = 0.0) -> bool:
    return all(
        JOINT_LOWER[k] + margin <= float(phi[k]) <= JOINT_UPPER[k] - margin for k in range(3)
    )


Triple = tuple[float, float, float]


def _solutions(x: float, y: float, z: float) -> list[Triple]:
    """Closed-form IK in plain floats (the hot path of the reference generator)."""
    planar = math.hypot(x, y)
    h = LAMBDA1 - z
    out: list[Triple] = []
    base = math.atan2(y, x)
    for t1, r in ((base, planar), (base + math.pi, -planar)):
        # Planar two-link: r = l2 cos(A) + l3 cos(B'), h = l2 sin(A) + l3 sin(B'),
        # with A = t2 and B' = t2 + t3 + pi/2, so cos(B' - A) = -sin(t3).
        d = (r * r + h * h - LAMBDA2**2 - LAMBDA3**2) / (2.0 * LAMBDA2 * LAMBDA3)
        if abs(d) > 1.0 + 1e-12:
            continue
        d = max(-1.0, min(1.0, d))
        acos_d = math.acos(d)
        for rel in (acos_d, -acos_d):
            t3 = rel - math.pi / 2.0
            t2 = math.atan2(h, r) - math.atan2(LAMBDA3 * math.sin(rel), LAMBDA2 + LAMBDA3 * math.cos(rel))
            phi = (_wrap(t1 - DH_OFFSET[0]), _wrap(t2 - DH_OFFSET[1]), _wrap(t3 - DH_OFFSET[2]))
            if all(max(abs(a - b) for a, b in zip(phi, s, strict=True)) > 1e-12 for s in out):
                out.append(phi)
    return out


def inverse_all(p: Angles) -> list[Vec]:
    """Every closed-form IK solution (phi1, phi2, phi3) for tool point p, up to four.

    Two base angles (facing the point, or reaching over the top backwards) times two
    elbow branches. Solutions are not filtered by joint limits; see `inverse`.
    """
    return [np.array(s) for s in _solutions(float(p[0]), float(p[1]), float(p[2]))]


def inverse(p: Angles, seed: Angles | None = None, margin: float = 0.0) -> Vec:
    """The IK solution within the joint limits closest to `seed` (default: home).

    Raises WorkspaceError naming the point when no solution is within the limits.
    """
    ref = (0.0, 0.0, 0.0) if seed is None else (float(seed[0]), float(seed[1]), float(seed[2]))
    sols = _solutions(float(p[0]), float(p[1]), float(p[2]))
    candidates = [s for s in sols if within_limits(s, margin)]
    if not candidates:
        reach = "outside the reachable workspace" if not sols else "past the joint limits"
        raise WorkspaceError(f"tool point ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m is {reach}")
    best = min(candidates, key=lambda s: (s[0] - ref[0]) ** 2 + (s[1] - ref[1]) ** 2 + (s[2] - ref[2]) ** 2)
    return np.array(best)


def solve_jacobian(phi: Angles, v: Angles) -> Vec:
    """w with J(phi) w = v, using J's structure (base rotation times a planar 2x2).

    With x = c1 rho, y = s1 rho: -s1 vx + c1 vy = rho w1, and
    c1 vx + s1 vy = rho2 w2 + rho3 w3, vz = z2 w2 + z3 w3. Raises ZeroDivisionError
    at a singularity (rho = 0, or a stretched or folded elbow).
    """
    s1, c1, _s2, c2, s23, _c23, rho, rho2, rho3 = _partials(phi)
    z2 = -LAMBDA2 * c2 + LAMBDA3 * s23
    z3 = LAMBDA3 * s23
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    radial = c1 * vx + s1 * vy
    det = rho2 * z3 - rho3 * z2
    return np.array([(-s1 * vx + c1 * vy) / rho, (radial * z3 - rho3 * vz) / det, (rho2 * vz - z2 * radial) / det])
