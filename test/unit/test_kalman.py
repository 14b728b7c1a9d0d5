"""The steady-state Kalman filter that fuses the speed reading (control.kalman), checked independently."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ehgo_control.control.baselines import PidController, pid_gains_from
from ehgo_control.control.controllers import kalman_tunings, make_controller
from ehgo_control.control.gains import JointGains
from ehgo_control.control.kalman import KalmanObserver, KalmanTuning, extended_model, kalman_model
from ehgo_control.control.types import Reference
from qarm_sim.sensors import ServoSpeed
from qarm_sim.specs import VELOCITY_UNIT

MU = 0.3
GAINS = JointGains(alpha1=20.0, alpha2=20.0, epsilon=0.01, gamma1=3.0, gamma2=3.0, gamma3=1.0, mu=MU,
                   saturation=15.0)


def test_the_discrete_model_is_the_continuous_one_integrated_finely():
    t = KalmanTuning(sigma_rate=50.0)
    ad, bd, qd = extended_model(MU, t)
    x0, u = np.array([0.3, -1.2, 4.0]), 2.5

    def f(_t: float, x: np.ndarray) -> list[float]:
        return [x[1], u / MU + x[2], 0.0]

    sol = solve_ivp(f, (0.0, t.period_s), x0, rtol=1e-12, atol=1e-14)
    assert np.allclose(ad @ x0 + bd * u, sol.y[:, -1], rtol=0, atol=1e-12)
    # Van Loan's Qd against the integral of e^{A s} G Qc G' e^{A' s} over the period, by quadrature.
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    s = np.linspace(0.0, t.period_s, 2001)
    terms = []
    for si in s:
        e = np.eye(3) + a * si + a @ a * si * si / 2.0  # exact: A is nilpotent
        terms.append(e[:, 2:3] @ e[:, 2:3].T * t.sigma_rate ** 2)
    assert np.allclose(qd, np.trapezoid(np.array(terms), s, axis=0), rtol=1e-6, atol=0)


def test_the_model_predicts_the_servo_s_speed_reading_on_a_trajectory_of_the_model():
    """The augmented rows (the low-pass of the angle difference and its delay line) against
    sensors.ServoSpeed itself, on angles that follow the model exactly (no quantisation)."""
    for filter_hz, delay in ((20.0, 1), (0.0, 0), (35.0, 3)):
        t = KalmanTuning(filter_hz=filter_hz, delay_steps=delay, angle_std=1e-4, resolution=0.0)
        m = kalman_model(MU, t)
        servo = ServoSpeed(1, t.period_s, filter_hz, delay, resolution=0.0)
        z = np.zeros(m.f.shape[0])
        z[:3] = (0.1, 0.0, 0.0)
        servo.reset(np.array([0.1]))
        rng = np.random.default_rng(3)
        for _ in range(400):
            u = float(rng.normal(0.0, 3.0))
            z = m.f @ z + m.g * u
            read = servo.update(np.array([z[0]]))
            # the servo's register rounds to 0.229 rev/min; the model's row is the value before it
            assert abs(float(m.h[1] @ z) - read[0]) <= VELOCITY_UNIT / 2 + 1e-12


def test_the_steady_state_gain_is_where_the_time_varying_filter_ends():
    t = KalmanTuning(sigma_rate=80.0, angle_std=2e-3, speed_std=0.1)
    m = kalman_model(MU, t)
    n = m.f.shape[0]
    p = np.eye(n) * 1.0  # a priori covariance, far from the steady state
    for _ in range(20000):
        s = m.h @ p @ m.h.T + m.r
        k = p @ m.h.T @ np.linalg.inv(s)
        p_post = (np.eye(n) - k @ m.h) @ p
        p = m.f @ p_post @ m.f.T + m.q
    assert np.allclose(k, m.k_both, rtol=1e-6, atol=1e-9)
    assert np.allclose(p, m.p_both, rtol=1e-6, atol=1e-12)


def test_the_filter_estimates_speed_and_sigma_of_a_noisy_double_integrator_better_than_the_ehgo():
    """A joint qdd = u / mu + sigma with a slow sigma, the angle quantised and noisy, the speed read as the
    servo gives it: the fusing filter's speed and sigma errors are below the EHGO's at the same mu."""
    from ehgo_control.control.observer import Ehgo

    h, steps, noise = 0.002, 4000, 3 * 2 * np.pi / 4096
    rng = np.random.default_rng(0)
    servo = ServoSpeed(1, h, 20.0, 1, noise_std=noise, seed=1)
    kal = KalmanObserver(GAINS, KalmanTuning(sigma_rate=30.0, angle_std=noise))
    ehgo = Ehgo(GAINS, "foh")
    q, qd = 0.0, 0.0
    servo.reset(np.array([q]))
    kal.reset(q, 0.0)
    ehgo.reset(q)
    y_prev = q
    errs = {"kalman": [], "ehgo": []}
    for k in range(steps):
        sigma = 2.0 * np.sin(2 * np.pi * 0.5 * k * h)
        u = MU * (-40.0 * q - 10.0 * qd)
        acc = u / MU + sigma
        q, qd = q + qd * h + 0.5 * acc * h * h, qd + acc * h
        v = servo.update(np.array([q]))[0]
        y = np.round((q + rng.normal(0.0, noise)) / (2 * np.pi / 4096)) * (2 * np.pi / 4096)
        a = kal.propagate(2_000_000, u, y_prev, y, v)
        b = ehgo.propagate(2_000_000, u, y_prev, y)
        y_prev = y
        if k > steps // 4:
            errs["kalman"].append((a[1] - qd, a[2] - sigma))
            errs["ehgo"].append((b[1] - qd, b[2] - sigma))
    rms = {name: np.sqrt(np.mean(np.square(e), axis=0)) for name, e in errs.items()}
    assert (rms["kalman"] < 0.5 * rms["ehgo"]).all(), rms


def test_a_sample_without_a_reading_and_lost_samples_are_bridged_by_the_model():
    kal = KalmanObserver(GAINS, KalmanTuning())
    kal.reset(0.0, 0.0)
    a = kal.propagate(2_000_000, 1.0, 0.0, 0.0, None)
    b = KalmanObserver(GAINS, KalmanTuning())
    b.reset(0.0, 0.0)
    assert a == b.propagate(2_000_000, 1.0, 0.0, 0.0, float("nan"))  # NaN: the angle-only gain too
    # three periods in one gap: two predictions, then the update
    c, d = KalmanObserver(GAINS, KalmanTuning()), KalmanObserver(GAINS, KalmanTuning())
    c.reset(0.0, 0.0)
    d.reset(0.0, 0.0)
    m = d.model
    z = m.f @ (m.f @ d.x + m.g) + m.g
    d._z = z  # the two predictions by hand
    assert np.allclose(c.propagate(6_000_000, 1.0, 0.0, 0.01, 0.2), d.propagate(2_000_000, 1.0, 0.0, 0.01, 0.2))


def test_bad_tunings_are_refused_with_the_parameter_named():
    for bad, name in (({"kalman_sigma_rate": [0.0] * 4}, "sigma_rate"), ({"kalman_speed_std": -1.0}, "speed_std"),
                      ({"kalman_delay_steps": 99}, "delay_steps"), ({"kalman_sigma_rate": [1.0]}, "kalman_sigma_rate")):
        with pytest.raises(ValueError, match=name):
            kalman_tunings(bad, 4)


def test_controllers_say_whether_they_take_the_speed_reading():
    from ehgo_control.control.baselines import default_pid_values
    from ehgo_control.control.gains import default_values

    values = {**default_values(), **default_pid_values()}
    assert make_controller("kalman", values).uses_speed  # type: ignore[union-attr]
    assert not make_controller("kalman", {**values, "kalman_use_speed": False}).uses_speed  # type: ignore[union-attr]
    assert not getattr(make_controller("ehgo", values), "uses_speed", False)
    assert make_controller("pid", {**values, "pid_use_speed": True}).uses_speed  # type: ignore[union-attr]


def test_the_pid_on_the_speed_reading_uses_it_and_falls_back_per_joint_where_it_is_missing():
    from ehgo_control.control.baselines import default_pid_values
    from ehgo_control.control.gains import default_values

    gains = pid_gains_from({**default_values(), **default_pid_values()})
    ref = Reference.hold([0.0] * 4)
    by_speed, by_difference = PidController(gains, use_speed=True), PidController(gains)
    for c in (by_speed, by_difference):
        c.step(0, [0.0] * 4, ref)
    a = by_speed.step(2_000_000, [0.001] * 4, ref, speed=[5.0, np.nan, 5.0, 5.0])
    b = by_difference.step(2_000_000, [0.001] * 4, ref)
    assert a.eta2[1] == b.eta2[1]  # no reading: the difference
    assert a.eta2[0] != b.eta2[0] and a.eta2[0] > 0
