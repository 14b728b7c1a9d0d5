"""Tracking and estimation metrics of a run, from aligned arrays (no ROS).

Joint error is the true angle minus the reference (the twin knows the truth); the
end-effector error is |FK(q) - FK(r)|. The true lumped unknown of eq. (3) as the
controller's model sees it is sigma_k = qdd_k - u_k / mu_k, with qdd the mean true
acceleration over a control period and u_k the command applied during it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from qarm_sim import kinematics

Vec = NDArray[np.float64]


def tool_points(q: Vec) -> Vec:
    return np.array([kinematics.forward(row) for row in q])


def true_sigma(qdd_prev: Vec, u: Vec, mu: Vec) -> Vec:
    """sigma over the period ending at sample k (row k), from the command sent at k - 1.

    Row 0 has no period before it and is NaN.
    """
    sigma = np.full_like(qdd_prev, np.nan)
    sigma[1:] = qdd_prev[1:] - u[:-1] / mu[None, :]
    return sigma


def _per_joint(joints: list[str], values: Vec) -> dict[str, float]:
    return {j: float(v) for j, v in zip(joints, values, strict=True)}


def rms(x: Vec, axis: int = 0) -> Vec:
    """RMS ignoring NaN; NaN where a column has no value (e.g. no observer in position mode)."""
    sq = x * x
    count = np.sum(np.isfinite(sq), axis=axis)
    total = np.nansum(sq, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, np.sqrt(total / np.maximum(count, 1)), np.nan)


def tracking_metrics(
    joints: list[str], t: Vec, q: Vec, r: Vec, qd: Vec, eta2: Vec, sigma: Vec, sigma_hat: Vec,
    u: Vec, u_raw: Vec, saturation: Vec, from_t: float, radius: float, arm_joints: int = 3,
) -> dict[str, Any]:
    """Metrics over samples with t >= from_t. Joint metrics cover the arm joints that move the tool."""
    sel = t >= from_t
    if not sel.any():
        raise ValueError(f"no sample after t = {from_t} s")
    err = (q - r)[sel]
    ee = np.linalg.norm(tool_points(q[sel]) - tool_points(r[sel]), axis=1)
    moving = joints[:arm_joints]
    sat = np.abs(u_raw[sel]) > saturation[None, :]
    return {
        "joint_error_max_rad": _per_joint(moving, np.max(np.abs(err[:, :arm_joints]), axis=0)),
        "joint_error_rms_rad": _per_joint(moving, rms(err[:, :arm_joints])),
        "ee_error_max_m": float(np.max(ee)),
        "ee_error_rms_m": float(np.sqrt(np.mean(ee * ee))),
        "ee_error_max_pct": float(100.0 * np.max(ee) / radius) if radius > 0 else float("nan"),
        "velocity_estimate_error_rms": _per_joint(joints, rms((eta2 - qd)[sel])),
        "sigma_estimate_error_rms": _per_joint(joints, rms((sigma_hat - sigma)[sel])),
        "sigma_rms": _per_joint(joints, rms(sigma[sel])),
        "saturation_fraction": _per_joint(joints, sat.mean(axis=0)),
        "samples": int(sel.sum()),
    }


def check_claims(metrics: dict[str, Any], claims: dict[str, float]) -> list[dict[str, Any]]:
    """Rows (claim, bound, measured, pass) for the bounds a scenario states."""
    rows = []
    for name, bound in claims.items():
        value = metrics.get(name)
        if isinstance(value, dict):
            value = max(value.values())
        if value is None:
            continue
        rows.append({"claim": name, "bound": float(bound), "measured": float(value), "pass": bool(value < bound)})
    return rows
