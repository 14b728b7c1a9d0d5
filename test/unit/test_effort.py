"""Effort metrics: what a controller asks of the motors, checked on signals whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from ehgo_control.analysis.metrics import effort_metrics, power_share_above, power_spectrum

T = 0.002
JOINTS = ["a", "b"]


def _signals(n=2000):
    t = np.arange(n) * T
    slow = np.sin(2 * np.pi * 1.0 * t)  # 1 Hz
    fast = 0.5 * np.sin(2 * np.pi * 25.0 * t)  # 25 Hz chatter, 20 samples a period
    return t, np.column_stack([slow, slow + fast])


def test_total_variation_per_second_matches_the_signal_s_own():
    t, u = _signals()
    m = effort_metrics(JOINTS, t, u, u, np.array([15.0, 15.0]), np.array([0.1, 0.1]), T, 0.0)
    # A 1 Hz sine of amplitude 1 travels 4 per period: 4 per second.
    assert m["u_tv_per_s"]["a"] == pytest.approx(4.0, rel=0.01)
    # The 25 Hz part moves 4 * 0.5 * 25 = 50 per second; with the slow part on top, between 50 and 54.
    assert 49.5 <= m["u_tv_per_s"]["b"] <= 54.0
    assert m["u_tv_per_s"]["total"] == pytest.approx(m["u_tv_per_s"]["a"] + m["u_tv_per_s"]["b"])
    assert m["u_rms"]["a"] == pytest.approx(1 / np.sqrt(2), rel=1e-3)
    assert m["duty_rms"]["a"] == pytest.approx(0.1 / np.sqrt(2), rel=1e-3)


def test_power_above_20_hz_is_the_chatter_s_share():
    _t, u = _signals()
    share = power_share_above(u, 1 / T)
    assert share[0] < 1e-6
    # power 0.5 at 1 Hz, 0.125 at 25 Hz
    assert share[1] == pytest.approx(0.125 / 0.625, rel=1e-3)


def test_a_gap_is_not_counted_as_a_jump():
    t, u = _signals()
    keep = np.ones(len(t), dtype=bool)
    keep[500:600] = False  # 100 samples lost: u jumps across the gap
    m_gap = effort_metrics(JOINTS, t[keep], u[keep], u[keep], np.full(2, 15.0), np.full(2, 0.1), T, 0.0)
    assert m_gap["u_tv_per_s"]["a"] == pytest.approx(4.0, rel=0.02)
    naive = np.abs(np.diff(u[keep][:, 0])).sum() / (len(t[keep]) * T)
    assert naive > 1.05 * m_gap["u_tv_per_s"]["a"]  # what pairing across the gap would have said


def test_the_limit_share_counts_duty_and_saturation():
    t = np.arange(100) * T
    u = np.zeros((100, 2))
    u_raw = np.zeros((100, 2))
    u[:10, 0] = 12.0  # xi u = 1.2: at the duty limit
    u_raw[90:, 1] = 20.0  # Gamma beyond S = 15
    m = effort_metrics(JOINTS, t, u, u_raw, np.array([15.0, 15.0]), np.array([0.1, 0.1]), T, 0.0)
    assert m["limit_fraction"]["a"] == pytest.approx(0.1)
    assert m["limit_fraction"]["b"] == pytest.approx(0.1)
    assert m["limit_fraction"]["any"] == pytest.approx(0.2)


def test_only_samples_after_the_transient_count():
    t, u = _signals()
    u = u.copy()
    u[:500] += np.random.default_rng(0).normal(0.0, 5.0, (500, 2))
    m = effort_metrics(JOINTS, t, u, u, np.full(2, 15.0), np.full(2, 0.1), T, 1.0)
    assert m["u_tv_per_s"]["a"] == pytest.approx(4.0, rel=0.01)


@pytest.mark.parametrize("n", [1000, 1001])
def test_the_power_spectrum_is_scipy_s_periodogram(n):
    """metrics.power_spectrum (numpy's FFT, no scipy.signal import) against scipy's own periodogram."""
    from scipy.signal import periodogram

    x = np.random.default_rng(n).normal(size=(n, 3)) + np.array([1.0, -2.0, 0.5])
    f, pxx = power_spectrum(x, 500.0)
    f_ref, p_ref = periodogram(x, fs=500.0, detrend="constant", axis=0)
    np.testing.assert_allclose(f, f_ref)
    np.testing.assert_allclose(pxx, p_ref, rtol=1e-10, atol=1e-15)
