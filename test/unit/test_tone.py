"""The internal-model filter (control.kalman with a tone) and its frequency estimate (control.tone),
checked against independent computations."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from ehgo_control.control import tone
from ehgo_control.control.controllers import kalman_tunings
from ehgo_control.control.gains import JointGains
from ehgo_control.control.kalman import KalmanObserver, KalmanTuning, extended_model, kalman_model
from ehgo_control.control.tone import Peak, ToneBand, ToneEstimator, grid_index, peak_frequency, tone_grid
from qarm_sim.sensors import ServoSpeed

MU = 0.3
GAINS = JointGains(alpha1=20.0, alpha2=20.0, epsilon=0.01, gamma1=3.0, gamma2=3.0, gamma3=1.0, mu=MU,
                   saturation=15.0)
STEP = 2 * math.pi / 4096


@pytest.mark.parametrize("f_true", [0.6, 1.37, 3.3, 4.9])
def test_the_peak_of_a_noisy_tone_is_its_frequency(f_true):
    rate, rng = 50.0, np.random.default_rng(int(f_true * 100))
    t = np.arange(200) / rate  # 4 s
    x = 2.0 * np.sin(2 * np.pi * f_true * t + 0.7) + 0.5 * t + rng.normal(0.0, 0.5, t.size)  # a trend too
    peak = peak_frequency(x, rate, 0.25, 5.0)
    assert peak is not None and abs(peak.f_hz - f_true) < 0.02 * f_true + 0.01


def test_a_flat_signal_or_an_empty_band_gives_no_frequency():
    assert peak_frequency(np.ones(100), 50.0, 0.25, 5.0) is None
    assert peak_frequency(np.sin(np.arange(100.0)), 50.0, 30.0, 40.0) is None  # above Nyquist
    assert peak_frequency(np.ones(4), 50.0, 0.25, 5.0) is None


def test_the_estimator_waits_for_its_first_history_then_follows_and_forgets_on_reset():
    band = ToneBand(window_s=4.0, first_s=1.0)
    est = ToneEstimator(band, 0.002)
    f_seen = []
    for k in range(3000):  # 6 s at 500 Hz
        f_seen.append(est.push(math.sin(2 * math.pi * 2.2 * k * 0.002)))
    assert all(f is None for f in f_seen[:490])  # 1 s of history first
    assert f_seen[-1] is not None and abs(f_seen[-1] - 2.2) < 0.02
    est.push(float("nan"))  # a lost sample changes nothing
    assert est.f_hz == f_seen[-1]
    est.reset()
    assert est.f_hz is None and est.push(1.0) is None


def test_the_grid_spans_the_band_in_its_ratio_and_the_nearest_point_is_found_on_a_log_scale():
    band = ToneBand(low_hz=0.25, high_hz=5.0, grid_ratio=1.02)
    g = tone_grid(band)
    assert g[0] == 0.25 and g[-1] >= 5.0 > g[-2]
    assert np.allclose(g[1:] / g[:-1], 1.02)
    for f in (0.3, 1.0, 4.99):
        i = grid_index(g, f)
        assert all(abs(math.log(g[i] / f)) <= abs(math.log(x / f)) for x in g)


@pytest.mark.parametrize(("kwargs", "name"), [({"low_hz": 0.0}, "low_hz"), ({"low_hz": 6.0}, "low_hz < high_hz"),
                                              ({"first_s": 5.0}, "first_s"), ({"decimate": 0}, "decimate"),
                                              ({"grid_ratio": 1.0}, "grid_ratio"), ({"every_s": math.nan}, "every_s")])
def test_bad_bands_are_refused_with_the_value_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ToneBand(**kwargs)


def test_bad_tone_values_of_the_node_are_refused_with_the_parameter_named():
    for bad, name in (({"kalman_tone_rate": [-1.0] * 4}, "tone_rate"),
                      ({"kalman_tone_rate": [1.0]}, "kalman_tone_rate"),
                      ({"kalman_tone_band": [5.0, 1.0]}, "high_hz"), ({"kalman_tone_band": [1.0]}, "kalman_tone_band")):
        with pytest.raises(ValueError, match=name):
            kalman_tunings(bad, 4)


def test_the_tone_model_is_the_continuous_one_integrated_finely():
    omega = 2 * math.pi * 1.7
    t = KalmanTuning(sigma_rate=40.0, tone_rate=300.0)
    ad, bd, qd = extended_model(MU, t, omega)
    x0, u = np.array([0.3, -1.2, 4.0, 2.0, -5.0]), 2.5

    def f(_t: float, x: np.ndarray) -> list[float]:
        return [x[1], u / MU + x[2] + x[3], 0.0, x[4], -omega * omega * x[3]]

    sol = solve_ivp(f, (0.0, t.period_s), x0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert np.allclose(ad @ x0 + bd * u, sol.y[:, -1], rtol=0, atol=1e-11)
    a = np.zeros((5, 5))
    a[0, 1] = a[1, 2] = a[1, 3] = a[3, 4] = 1.0
    a[4, 3] = -omega * omega
    qc = np.diag([0.0, 0.0, t.sigma_rate ** 2, 0.0, t.tone_rate ** 2])
    s = np.linspace(0.0, t.period_s, 2001)
    terms = [expm(a * si) @ qc @ expm(a * si).T for si in s]
    assert np.allclose(qd, np.trapezoid(np.array(terms), s, axis=0), rtol=1e-6, atol=1e-20)


def test_the_tone_model_s_steady_state_gain_is_where_the_time_varying_filter_ends():
    t = KalmanTuning(sigma_rate=30.0, angle_std=2e-3, speed_std=0.1, tone_rate=300.0)
    m = kalman_model(MU, t, 2 * math.pi * 2.0)
    n = m.f.shape[0]
    p = np.eye(n)
    for _ in range(30000):
        k = p @ m.h.T @ np.linalg.inv(m.h @ p @ m.h.T + m.r)
        p = m.f @ ((np.eye(n) - k @ m.h) @ p) @ m.f.T + m.q
    assert m.m == 5 and n == 5 + 1 + t.delay_steps
    assert np.allclose(k, m.k_both, rtol=1e-5, atol=1e-9)


def _track(tuning: KalmanTuning, f_sigma: float, seconds: float = 8.0, amplitude: float = 10.0,
           seen: list[tuple[float, ...]] | None = None) -> tuple[float, KalmanObserver]:
    """RMS error of sigma_hat over the last half of a run of a noisy, quantised double integrator
    qdd = u / mu + sigma with sigma = amplitude sin(2 pi f t) + 1, the speed read as the servo gives it;
    `seen` collects every sample's estimates and whether the tone is in."""
    h, noise = 0.002, STEP
    steps = round(seconds / h)
    rng = np.random.default_rng(0)
    servo = ServoSpeed(1, h, 20.0, 1, noise_std=noise, seed=1)
    obs = KalmanObserver(GAINS, tuning)
    q = qd = 0.0
    servo.reset(np.array([q]))
    obs.reset(q, 0.0)
    err = []
    for k in range(steps):
        sigma = amplitude * math.sin(2 * math.pi * f_sigma * k * h) + 1.0
        u = MU * (-400.0 * q - 40.0 * qd)
        acc = u / MU + sigma
        q, qd = q + qd * h + 0.5 * acc * h * h, qd + acc * h
        v = servo.update(np.array([q]))[0]
        y = round((q + rng.normal(0.0, noise)) / STEP) * STEP
        est = obs.propagate(2_000_000, u, 0.0, y, v)
        if seen is not None:
            seen.append((*est, float(obs.tone_on)))
        if k > steps // 2:
            err.append(est[2] - sigma)
    return float(np.sqrt(np.mean(np.square(err)))), obs


def test_the_internal_model_tracks_a_sinusoidal_sigma_the_random_walk_lags_at_any_rate():
    rms_tone, obs = _track(KalmanTuning(sigma_rate=5.0, angle_std=STEP, tone_rate=30.0), 3.1)
    assert obs.f_hz is not None and abs(obs.f_hz / 3.1 - 1.0) < 0.03  # the grid point found
    for rate in (5.0, 20.0, 40.0, 80.0):  # the plain filter's best is near 40 here (4 rad/s^2)
        rms_plain, _ = _track(KalmanTuning(sigma_rate=rate, angle_std=STEP), 3.1)
        assert rms_tone < 0.25 * rms_plain, (rate, rms_tone, rms_plain)


def test_a_new_frequency_changes_the_gains_not_the_state():
    obs = KalmanObserver(GAINS, KalmanTuning(tone_rate=100.0))
    obs.reset(0.1, 0.0)
    before_model, before = obs.model, obs.x
    i = grid_index(obs.grid, 3.0)
    obs._at, obs.model = i, obs._tone_model(i)  # what propagate does when the estimate moves
    assert obs.model is not before_model and np.array_equal(obs.x, before)
    assert obs._tone_model(i) is obs.model  # each grid point's Riccati equation is solved once
    assert obs.f_hz == pytest.approx(obs.grid[i])


def test_warming_solves_each_frequency_once_and_a_new_mu_solves_them_again_keeping_the_state():
    obs = KalmanObserver(GAINS, KalmanTuning(tone_rate=100.0, band=ToneBand(low_hz=1.0, high_hz=2.0)))
    assert obs.warm() == len(obs.grid) - 1 and obs.warm() == 0  # the start point was solved already
    obs.reset(0.2, 0.0)
    model, x = obs.model, obs.x
    obs.set_gains(replace(GAINS, alpha1=30.0))  # the law's gain: the filter unchanged
    assert obs.model is model
    obs.set_gains(replace(GAINS, mu=0.5))
    assert obs.model is not model and not np.allclose(obs.model.g, model.g) and np.array_equal(obs.x, x)
    assert obs.warm() == len(obs.grid) - 1


def test_without_a_tone_the_filter_is_the_plain_one():
    a, b = KalmanObserver(GAINS, KalmanTuning()), KalmanObserver(GAINS, KalmanTuning(tone_rate=0.0))
    assert a.f_hz is None and a.model.m == 3
    for obs in (a, b):
        obs.reset(0.0, 0.0)
    for k in range(50):
        assert a.propagate(2_000_000, 1.0, 0.0, 1e-3 * k, 0.1) == b.propagate(2_000_000, 1.0, 0.0, 1e-3 * k, 0.1)


def test_the_prominence_tells_a_tone_from_white_noise():
    rate, n = 50.0, 200  # the estimator's 4 s at 50 Hz
    noise = [peak_frequency(np.random.default_rng(s).normal(size=n), rate, 0.25, 5.0) for s in range(300)]
    prominences = np.array([p.prominence for p in noise if p is not None])
    # the peak is never below its floor's median, unless it is the flank of one outside the band (0)
    assert prominences.size == 300 and np.all((prominences >= 1.0) | (prominences == 0.0))
    assert np.mean(prominences >= 40.0) < 0.01  # a gate of 40 or more rarely opens on noise
    t = np.arange(n) / rate
    for s in range(20):  # a tone of 4.5 times the noise's power stands far out
        x = 3.0 * np.sin(2 * np.pi * 1.9 * t + s) + np.random.default_rng(s).normal(size=n)
        peak = peak_frequency(x, rate, 0.25, 5.0)
        assert peak is not None and peak.prominence > 100.0 and abs(peak.f_hz - 1.9) < 0.05


GATED = KalmanTuning(sigma_rate=5.0, angle_std=STEP, tone_rate=30.0, band=ToneBand(gate=60.0))


def test_a_gate_holds_the_tone_out_without_one_the_estimates_then_are_the_plain_filter_s():
    seen: list[tuple[float, ...]] = []
    plain: list[tuple[float, ...]] = []
    _, obs = _track(GATED, 3.1, amplitude=0.0, seen=seen)
    _track(KalmanTuning(sigma_rate=5.0, angle_std=STEP), 3.1, amplitude=0.0, seen=plain)
    assert not obs.tone_on and obs.f_hz is None and obs._estimator is not None
    assert 1.0 <= obs._estimator.prominence < 60.0
    assert [e[:3] for e in seen] == [e[:3] for e in plain]  # sample by sample, to the last bit


def test_a_gate_lets_a_tone_in_bumplessly_and_then_tracks_as_the_ungated_filter():
    seen: list[tuple[float, ...]] = []
    rms_gated, obs = _track(GATED, 3.1, seen=seen)
    rms_open, _ = _track(replace(GATED, band=ToneBand()), 3.1)
    rms_plain, _ = _track(KalmanTuning(sigma_rate=40.0, angle_std=STEP), 3.1)
    assert obs.tone_on and obs.f_hz is not None and abs(obs.f_hz / 3.1 - 1.0) < 0.03
    assert rms_gated < 0.25 * rms_plain and rms_gated < 1.5 * rms_open
    on = np.array([e[3] for e in seen])
    k = int(np.argmax(on))  # the first sample with the tone in
    assert 490 <= k <= 600 and np.all(on[k:] == 1.0)  # once the first estimate is made, and for good
    jumps = np.abs(np.diff([e[2] for e in seen]))
    assert max(jumps[k - 1], jumps[k]) <= np.max(jumps[k - 200:k - 1])  # the hand-over: no step beyond the noise's
    assert jumps[k - 1] > 0.0  # nor a sample held over: the first one with the tone in starts from the shadow's now


def test_a_gate_at_or_below_one_is_always_met_the_tone_is_in_from_the_start():
    a = KalmanObserver(GAINS, KalmanTuning(tone_rate=100.0))
    b = KalmanObserver(GAINS, KalmanTuning(tone_rate=100.0, band=ToneBand(gate=1.0)))
    for obs in (a, b):
        obs.reset(0.0, 0.0)
        assert obs.tone_on
    for k in range(1500):
        u = math.sin(0.01 * k)
        assert a.propagate(2_000_000, u, 0.0, 1e-3 * math.sin(0.02 * k), 0.1) == \
            b.propagate(2_000_000, u, 0.0, 1e-3 * math.sin(0.02 * k), 0.1)


def test_bad_gates_are_refused_with_the_value_named():
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="gate"):
            ToneBand(gate=bad)
    with pytest.raises(ValueError, match="gate"):
        kalman_tunings({"kalman_tone_gate": -2.0}, 4)


def test_the_flank_of_a_peak_below_the_band_is_no_tone_within_it_a_tone_on_an_edge_is():
    rate, n = 50.0, 200
    t = np.arange(n) / rate
    rng = np.random.default_rng(3)
    slow = 5.0 * np.sin(2 * np.pi * 0.125 * t + 0.3) + rng.normal(0.0, 0.1, n)  # the circle's own frequency
    peak = peak_frequency(slow, rate, 0.5, 5.0)
    assert peak is not None and peak.prominence == 0.0
    for f_edge in (0.5, 5.0):
        x = np.sin(2 * np.pi * f_edge * t + 0.3) + rng.normal(0.0, 0.1, n)
        peak = peak_frequency(x, rate, 0.5, 5.0)
        assert peak is not None and peak.prominence > 100.0 and abs(peak.f_hz - f_edge) < 0.05


def test_the_gate_opens_at_its_value_and_closes_only_below_half_of_it(monkeypatch):
    seen = iter([12.0, 7.0, 4.0, 7.0, 10.0])
    monkeypatch.setattr(tone, "peak_frequency", lambda *_: Peak(1.0, next(seen)))
    band = ToneBand(gate=10.0, first_s=0.1, every_s=0.02, decimate=1)
    est = ToneEstimator(band, 0.02)  # one estimate per sample once 8 samples of history are there
    verdicts = []
    for k in range(12):
        est.push(float(k))
        verdicts.append(est.present)
    assert verdicts == [False] * 7 + [True, True, False, False, True]  # held out until a tone is shown


def _estimates(band: ToneBand, x: np.ndarray) -> list[tuple[float | None, float, bool]]:
    """The estimator's (f_hz, prominence, present) after each 0.1 s of samples at 500 Hz."""
    est = ToneEstimator(band, 0.002)
    out = []
    for k, xk in enumerate(x):
        est.push(float(xk))
        if k % 50 == 49:
            out.append((est.f_hz, est.prominence, est.present))
    return out


T8 = np.arange(4000) * 0.002  # 8 s at 500 Hz


def test_a_present_tone_is_tracked_a_transient_elsewhere_in_the_band_neither_moves_nor_closes_it():
    rng = np.random.default_rng(0)
    x = np.sin(2 * np.pi * 4.5 * T8) + rng.normal(0.0, 0.3, T8.size)
    x += 8.0 * np.exp(-(((T8 - 2.6) / 0.3) ** 2))  # a broad low hump, as the start-up blend leaves in sigma_hat
    tracked = _estimates(ToneBand(gate=40.0), x)[9:]  # from the first estimate (1 s) on
    assert all(p and f is not None and abs(f - 4.5) < 0.05 for f, _, p in tracked)
    searched = _estimates(ToneBand(gate=40.0, track=0.0), x)[9:]  # the whole band at every renewal
    assert any(f is not None and f < 1.0 for f, _, _ in searched)  # the hump outgrew the tone


def test_a_steady_tone_is_estimated_alike_tracked_or_not_and_a_new_one_is_found_once_the_old_one_is_lost():
    rng = np.random.default_rng(1)
    steady = np.sin(2 * np.pi * 2.3 * T8 + 0.4) + rng.normal(0.0, 0.3, T8.size)
    assert _estimates(ToneBand(gate=40.0), steady) == _estimates(ToneBand(gate=40.0, track=0.0), steady)
    t = np.arange(6000) * 0.002
    x = np.where(t < 3.0, np.sin(2 * np.pi * 4.0 * t), np.sin(2 * np.pi * 1.2 * t)) + rng.normal(0.0, 0.3, t.size)
    seen = _estimates(ToneBand(gate=40.0), x)
    assert all(f is not None and abs(f - 4.0) < 0.05 for f, _, _ in seen[10:30])
    assert all(p and f is not None and abs(f - 1.2) < 0.05 for f, _, p in seen[80:])  # 5 s after the change


def test_bad_tracking_windows_are_refused_with_the_value_named():
    for bad in (-1.0, 101.0, math.nan):
        with pytest.raises(ValueError, match="track"):
            ToneBand(track=bad)
    with pytest.raises(ValueError, match="track"):
        kalman_tunings({"kalman_tone_track": -3.0}, 4)
