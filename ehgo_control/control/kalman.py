"""A steady-state Kalman filter of the EHGO's extended model that fuses the servo's speed reading.

Per joint, the model eqs. (16)-(18) are built on (eq. 2, with sigma of eq. 3):
    eta1' = eta2,   eta2' = u / mu + sigma,   sigma' = w  (white, intensity sigma_rate^2),
so that with sigma a random walk the filter is Kalata's alpha-beta-gamma tracker (IEEE TAES 1984),
discretised exactly (u held over the period T, as the servo bus holds it; the process noise by
Van Loan's method). It measures:
- the angle y = eta1 + n_y, var(n_y) = q^2 / 12 + angle_std^2 (12-bit quantisation, q = 2 pi / 4096,
  Widrow & Kollar; encoder noise on top);
- the speed reading v, modelled as the twin's sensors.ServoSpeed assumes it: the servo's angle
  difference over each period, low-passed at filter_hz (a = exp(-2 pi filter_hz T)), delay_steps
  periods late, in Dynamixel steps of 0.229 rev/min: v = s_{k-d} + n_v, var(n_v) = VELOCITY_UNIT^2 / 12
  + speed_std^2. The servo's angle has the angle's noise (quantisation and angle_std), so its
  difference enters the filter as process noise of variance (1 - a)^2 2 var(n_y) / T^2 (taken white:
  its MA(1) correlation, and any correlation with n_y, are left out).
The state is augmented with the filter and its delay line, z = (eta1, eta2, sigma, s_k, ..., s_{k-d}).
The gain is the steady-state one of the discrete algebraic Riccati equation
(scipy.linalg.solve_discrete_are), in filter form: z- = F z + G u, z = z- + K (m - H z-). A sample
without a speed reading (NaN, or none sent) takes the angle-only gain of the same model; states lost
between two samples are bridged by prediction alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.gains import JointGains
from qarm_sim.sensors import SPEED_DELAY_STEPS, SPEED_FILTER_HZ
from qarm_sim.specs import CONTROL_RATE_HZ, ENCODER_RESOLUTION, VELOCITY_UNIT

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class KalmanTuning:
    """The noise levels the filter is tuned by, and what it assumes of the speed reading."""

    sigma_rate: float = 50.0  # rad/s^3 per sqrt(Hz): how fast sigma may wander (by hand: 30-100 on the twin)
    angle_std: float = 0.0  # rad, encoder noise beyond the quantisation
    speed_std: float = 0.05  # rad/s, speed-reading noise beyond its 0.229 rev/min steps
    use_speed: bool = True  # False: the angle alone (the alpha-beta-gamma tracker)
    filter_hz: float = SPEED_FILTER_HZ  # the speed reading's assumed low-pass (0: none)
    delay_steps: int = SPEED_DELAY_STEPS  # periods the speed reading is assumed to lag
    period_s: float = 1.0 / CONTROL_RATE_HZ
    resolution: float = ENCODER_RESOLUTION

    def __post_init__(self) -> None:
        for name in ("sigma_rate", "period_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"kalman {name} must be finite and > 0, got {getattr(self, name)}")
        for name in ("angle_std", "speed_std", "filter_hz", "resolution"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"kalman {name} must be finite and >= 0, got {getattr(self, name)}")
        if not 0 <= self.delay_steps <= 50:
            raise ValueError(f"kalman delay_steps must be within 0..50, got {self.delay_steps}")
        if self.resolution == 0.0 and self.angle_std == 0.0:
            raise ValueError("kalman: an exact angle (resolution 0 and angle_std 0) leaves nothing to filter")


@dataclass(frozen=True)
class KalmanModel:
    """The augmented discrete model and its steady-state gains (filter form)."""

    f: Vec  # z_{k+1} = f z_k + g u_k + noise
    g: Vec
    h: Vec  # the two measurement rows: angle, speed reading
    q: Vec  # process noise covariance
    r: Vec  # measurement noise covariance (2 x 2)
    k_both: Vec  # gain with both measurements (n x 2)
    k_angle: Vec  # gain with the angle alone (n x 1)
    p_both: Vec  # the a-priori steady-state covariance with both


def extended_model(mu: float, t: KalmanTuning) -> tuple[Vec, Vec, Vec]:
    """(Ad, Bd, Qd) of (eta1, eta2, sigma) over one period: exact ZOH, Van Loan's process noise."""
    from scipy.linalg import expm  # 0.4 s of import: a controller node of another mode starts without it

    h = t.period_s
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    b = np.array([0.0, 1.0 / mu, 0.0])
    big = np.zeros((4, 4))
    big[:3, :3], big[:3, 3] = a, b
    phi = expm(big * h)
    ad, bd = phi[:3, :3], phi[:3, 3]
    w = np.zeros((6, 6))  # Van Loan: [[-A, G Qc G'], [0, A']]
    w[:3, :3], w[3:, 3:] = -a, a.T
    w[2, 5] = t.sigma_rate ** 2
    e = expm(w * h)
    qd = e[3:, 3:].T @ e[:3, 3:]
    return ad, bd, 0.5 * (qd + qd.T)


def kalman_model(mu: float, t: KalmanTuning) -> KalmanModel:
    """The extended model augmented with the servo's speed reading (its low-pass and delay line), and its
    steady-state filter gains from the discrete Riccati equation, with the reading and without."""
    from scipy.linalg import solve_discrete_are  # as in extended_model

    ad, bd, qd = extended_model(mu, t)
    d = t.delay_steps
    n = 4 + d
    h = t.period_s
    alpha = math.exp(-2.0 * math.pi * t.filter_hz * h) if t.filter_hz > 0.0 else 0.0
    f = np.zeros((n, n))
    g = np.zeros(n)
    gw = np.zeros((n, 3))  # how (eta1, eta2, sigma)'s process noise enters z
    f[:3, :3], g[:3], gw[:3, :3] = ad, bd, np.eye(3)
    # s_{k+1} = a s_k + (1 - a) (eta1_{k+1} - eta1_k) / T
    c = (1.0 - alpha) / h
    f[3, :3] = c * (ad[0] - np.array([1.0, 0.0, 0.0]))
    f[3, 3] = alpha
    g[3] = c * bd[0]
    gw[3, 0] = c
    for i in range(4, n):  # the delay line: s_{k-i+4}
        f[i, i - 1] = 1.0
    q = gw @ qd @ gw.T
    r_angle = t.resolution ** 2 / 12.0 + t.angle_std ** 2
    q[3, 3] += c * c * 2.0 * r_angle  # the servo differences its own (noisy, quantised) angle
    hm = np.zeros((2, n))
    hm[0, 0] = 1.0
    hm[1, n - 1] = 1.0
    r = np.diag([r_angle, VELOCITY_UNIT ** 2 / 12.0 + t.speed_std ** 2])
    q_reg = q + 1e-18 * np.eye(n)  # the delay line has no noise of its own
    p_both = solve_discrete_are(f.T, hm.T, q_reg, r)
    k_both = p_both @ hm.T @ np.linalg.inv(hm @ p_both @ hm.T + r)
    p_angle = solve_discrete_are(f.T, hm[:1].T, q_reg, r[:1, :1])
    k_angle = p_angle @ hm[:1].T / float(hm[0] @ p_angle @ hm[0] + r[0, 0])
    return KalmanModel(f, g, hm, q, r, k_both, k_angle, p_both)


class KalmanObserver:
    """The steady-state Kalman filter of one joint; estimates (eta1_hat, eta2_hat, sigma_hat) as the EHGO's.

    The gains' mu is the model's input gain; epsilon and gamma are not used (the noise levels of
    `tuning` take their place).
    """

    def __init__(self, gains: JointGains, tuning: KalmanTuning) -> None:
        self.tuning = tuning
        self.set_gains(gains)
        self._z = np.zeros(self.model.f.shape[0])

    @property
    def x(self) -> Vec:
        return self._z.copy()

    def estimates(self) -> tuple[float, float, float]:
        z = self._z
        return float(z[0]), float(z[1]), float(z[2])

    def set_gains(self, gains: JointGains) -> None:
        """A new mu (the model's input gain): the gains are recomputed, the state kept."""
        self.gains = gains
        self.model = kalman_model(gains.mu, self.tuning)

    def reset(self, y: float, speed: float | None = None) -> tuple[float, float, float]:
        """At the measured angle, at the speed read (or rest), with no unknown dynamics."""
        v = float(speed) if speed is not None and math.isfinite(speed) else 0.0
        z = np.full(self.model.f.shape[0], v)
        z[0], z[1], z[2] = float(y), v, 0.0
        self._z = z
        return self.estimates()

    def propagate(self, h_ns: int, u: float, y0: float, y1: float, speed: float | None = None
                  ) -> tuple[float, float, float]:
        """Advance over a gap of h_ns (whole periods: the ones missed by prediction alone) and take y1
        and the speed reading; u held. y0 is not used (the filter keeps its own angle)."""
        m = self.model
        periods = max(1, round(h_ns * 1e-9 / self.tuning.period_s))
        z = self._z
        for _ in range(periods):
            z = m.f @ z + m.g * u
        if self.tuning.use_speed and speed is not None and math.isfinite(speed):
            z = z + m.k_both @ (np.array([y1, speed]) - m.h @ z)
        else:
            z = z + m.k_angle[:, 0] * (y1 - float(m.h[0] @ z))
        self._z = z
        return self.estimates()
