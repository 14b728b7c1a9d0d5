"""Tracking and estimation metrics of a run, from aligned arrays (no ROS).

Joint error is the true angle minus the reference (the twin knows the truth); the
end-effector error is |FK(q) - FK(r)|. The true lumped unknown of eq. (3) as the
controller's model sees it is sigma_k = qdd_k - u_k / mu_k, with qdd the mean true
acceleration over a control period and u_k the command applied during it. The effort
metrics say what the controller asks of the motors (variation, RMS, limits, chatter).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.observer import sigma_of
from qarm_sim.kinematics import tool_points

Vec = NDArray[np.float64]


def consecutive(t: Vec, period_s: float) -> NDArray[np.bool_]:
    """True at row k when row k - 1 is the sample one period before it (by stamp, not by index).

    Row 0 and every row after a gap in the recording are False: a difference across them
    would pair samples that are not neighbours.
    """
    ok = np.zeros(len(t), dtype=bool)
    ok[1:] = np.abs(np.diff(t) - period_s) < 0.25 * period_s
    return ok


def missing_samples(t: Vec, period_s: float) -> int:
    """Samples absent between the first and the last row, at one per period."""
    if len(t) < 2:
        return 0
    return max(0, round((t[-1] - t[0]) / period_s) + 1 - len(t))


def true_sigma(t: Vec, qdd_prev: Vec, u: Vec, mu: Vec, period_s: float) -> Vec:
    """sigma_k = qdd_k - u_k / mu_k (eq. 3) over the period ending at row k, from the command sent at k - 1.

    NaN where row k - 1 is not the previous period's sample (row 0, or after a gap).
    """
    sigma = np.full_like(qdd_prev, np.nan)
    ok = consecutive(t, period_s)
    sigma[ok] = sigma_of(qdd_prev[ok], u[np.flatnonzero(ok) - 1], mu[None, :])
    return sigma


HIGH_FREQUENCY_HZ = 20.0


def power_spectrum(x: Vec, rate_hz: float) -> tuple[Vec, Vec]:
    """One-sided power spectral density of each column, its mean removed (numpy's FFT, boxcar window):
    scipy.signal.periodogram(x, rate_hz, detrend="constant", axis=0)'s numbers (the tests hold them
    equal), without importing scipy.signal (1.5 s here, most of analyze_run's own time)."""
    n = x.shape[0]
    spec = np.fft.rfft(x - x.mean(axis=0), axis=0)
    pxx = (np.abs(spec) ** 2) / (rate_hz * n)
    pxx[1:n // 2 + (n % 2)] *= 2.0  # one-sided: every bin but DC (and Nyquist when n is even) twice
    return np.asarray(np.fft.rfftfreq(n, 1.0 / rate_hz), dtype=np.float64), pxx


def power_share_above(x: Vec, rate_hz: float, f_hz: float = HIGH_FREQUENCY_HZ) -> Vec:
    """Per column, the share of the signal's power (its mean removed) at frequencies above f_hz."""
    if x.shape[0] < 4:
        return np.full(x.shape[1], np.nan)
    f, pxx = power_spectrum(x, rate_hz)
    total = pxx.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, pxx[f > f_hz].sum(axis=0) / np.where(total > 0, total, 1.0), 0.0)


def effort_metrics(
    joints: list[str], t: Vec, u: Vec, u_raw: Vec, saturation: Vec, xi: Vec, period_s: float, from_t: float,
) -> dict[str, Any]:
    """What the controller asks of the motors, over samples with t >= from_t.

    u is the signal sent (eq. 19), the commanded duty is v_k = xi_k u_k. Differences use
    consecutive samples only (see `consecutive`). "total" sums the joints' variation and
    power; the limit share counts samples where any joint is at the duty limit |v| >= 1 or
    at S (|Gamma| > S).
    """
    sel = t >= from_t
    if not sel.any():
        raise ValueError(f"no sample after t = {from_t} s")
    pair = consecutive(t, period_s) & sel
    pair[np.flatnonzero(sel)[0]] = False
    du = np.abs(u[pair] - u[np.flatnonzero(pair) - 1])
    span = max(float(pair.sum()) * period_s, period_s)
    tv = du.sum(axis=0) / span
    us, duty = u[sel], xi[None, :] * u[sel]
    at_limit = (np.abs(duty) >= 1.0) | (np.abs(u_raw[sel]) > saturation[None, :])
    high = power_share_above(us, 1.0 / period_s)
    power = np.var(us, axis=0)
    total_high = float(np.sum(high * power) / np.sum(power)) if np.sum(power) > 0 else 0.0
    return {
        "u_tv_per_s": {**_per_joint(joints, tv), "total": float(tv.sum())},
        "u_rms": {**_per_joint(joints, rms(us)), "total": float(np.sqrt(np.sum(rms(us) ** 2)))},
        "duty_rms": {**_per_joint(joints, rms(duty)), "total": float(np.sqrt(np.sum(rms(duty) ** 2)))},
        "limit_fraction": {**_per_joint(joints, at_limit.mean(axis=0)), "any": float(at_limit.any(axis=1).mean())},
        "u_power_above_20hz": {**_per_joint(joints, high), "total": total_high},
    }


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


def lost_messages(published: dict[str, int], recorded: dict[str, int]) -> dict[str, int]:
    """Per topic the sim published ("joint_states" relative, "/clock" absolute), how many the bag lacks."""
    out = {}
    for topic, n in published.items():
        key = topic if topic.startswith("/") else next((k for k in recorded if k.endswith("/" + topic)), None)
        got = recorded.get(key, 0) if key else 0
        if got < n:
            out[topic] = n - got
    return out


def check_claims(metrics: dict[str, Any], claims: dict[str, float], complete: bool = True) -> list[dict[str, Any]]:
    """Rows (claim, bound, measured, pass) for the bounds a scenario states.

    On an incomplete recording no claim passes or fails: `pass` is None (INCOMPLETE).
    """
    rows = []
    for name, bound in claims.items():
        value = metrics.get(name)
        if isinstance(value, dict):
            value = max(value.values())
        if value is None:
            continue
        rows.append({"claim": name, "bound": float(bound), "measured": float(value),
                     "pass": bool(value < bound) if complete else None})
    return rows
