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

With tone_rate > 0 the model carries an internal model of a sinusoidal disturbance (the internal-model
principle, Francis & Wonham, Automatica 1976): sigma = b + r1,
b' = w_b (the random walk above), r1' = r2, r2' = -omega^2 r1 + w_r (intensity tone_rate^2), so that
z = (eta1, eta2, b, r1, r2, s_k, ...). omega is the frequency of control.tone's estimate, taken from a
shadow filter of the plain model (the same noise levels, no tone: its sigma_hat is not shaped by the
omega it feeds), and the gains are those of the nearest point of tone_grid. With a detection gate
(band.gate > 1, control.tone) the oscillator is switched in only while the shadow's periodogram shows a
tone: until then the estimates are the shadow's, and when it opens the internal-model state starts from
the shadow's (b = its sigma, r1 = r2 = 0), so that the hand-over is bumpless; when the tone is lost the shadow's
estimates take over again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.gains import JointGains
from ehgo_control.control.tone import ToneBand, ToneEstimator, grid_index, tone_grid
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
    tone_rate: float = 0.0  # rad/s^4 per sqrt(Hz): how fast the sinusoid's amplitude may wander (0: no tone)
    band: ToneBand = field(default_factory=ToneBand)  # where the tone's frequency is looked for

    def __post_init__(self) -> None:
        for name in ("sigma_rate", "period_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"kalman {name} must be finite and > 0, got {getattr(self, name)}")
        for name in ("angle_std", "speed_std", "filter_hz", "resolution", "tone_rate"):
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
    m: int = 3  # the extended model's states: 3 (eta1, eta2, sigma), 5 with the tone (eta1, eta2, b, r1, r2)


def extended_model(mu: float, t: KalmanTuning, omega: float | None = None) -> tuple[Vec, Vec, Vec]:
    """(Ad, Bd, Qd) of (eta1, eta2, sigma), or with omega (rad/s) of (eta1, eta2, b, r1, r2), over one
    period: exact ZOH, Van Loan's process noise."""
    from scipy.linalg import expm  # 0.4 s of import: a controller node of another mode starts without it

    h = t.period_s
    m = 3 if omega is None else 5
    a = np.zeros((m, m))
    a[0, 1] = a[1, 2] = 1.0
    qc = np.zeros((m, m))
    qc[2, 2] = t.sigma_rate ** 2
    if omega is not None:
        a[1, 3] = a[3, 4] = 1.0
        a[4, 3] = -omega * omega
        qc[4, 4] = t.tone_rate ** 2
    b = np.zeros(m)
    b[1] = 1.0 / mu
    big = np.zeros((m + 1, m + 1))
    big[:m, :m], big[:m, m] = a, b
    phi = expm(big * h)
    ad, bd = phi[:m, :m], phi[:m, m]
    w = np.zeros((2 * m, 2 * m))  # Van Loan: [[-A, G Qc G'], [0, A']]
    w[:m, :m], w[m:, m:], w[:m, m:] = -a, a.T, qc
    e = expm(w * h)
    qd = e[m:, m:].T @ e[:m, m:]
    return ad, bd, 0.5 * (qd + qd.T)


def kalman_model(mu: float, t: KalmanTuning, omega: float | None = None) -> KalmanModel:
    """The extended model (with omega: and its tone) augmented with the servo's speed reading (its low-pass
    and delay line), and its steady-state filter gains from the discrete Riccati equation, with the reading
    and without."""
    from scipy.linalg import solve_discrete_are  # as in extended_model

    ad, bd, qd = extended_model(mu, t, omega)
    m = len(bd)
    d = t.delay_steps
    n = m + 1 + d
    h = t.period_s
    alpha = math.exp(-2.0 * math.pi * t.filter_hz * h) if t.filter_hz > 0.0 else 0.0
    f = np.zeros((n, n))
    g = np.zeros(n)
    gw = np.zeros((n, m))  # how the extended model's process noise enters z
    f[:m, :m], g[:m], gw[:m, :m] = ad, bd, np.eye(m)
    # s_{k+1} = a s_k + (1 - a) (eta1_{k+1} - eta1_k) / T
    c = (1.0 - alpha) / h
    f[m, :m] = c * (ad[0] - np.eye(m)[0])
    f[m, m] = alpha
    g[m] = c * bd[0]
    gw[m, 0] = c
    for i in range(m + 1, n):  # the delay line: s_{k-i+m+1}
        f[i, i - 1] = 1.0
    q = gw @ qd @ gw.T
    r_angle = t.resolution ** 2 / 12.0 + t.angle_std ** 2
    q[m, m] += c * c * 2.0 * r_angle  # the servo differences its own (noisy, quantised) angle
    hm = np.zeros((2, n))
    hm[0, 0] = 1.0
    hm[1, n - 1] = 1.0
    r = np.diag([r_angle, VELOCITY_UNIT ** 2 / 12.0 + t.speed_std ** 2])
    q_reg = q + 1e-18 * np.eye(n)  # the delay line has no noise of its own
    p_both = solve_discrete_are(f.T, hm.T, q_reg, r)
    k_both = p_both @ hm.T @ np.linalg.inv(hm @ p_both @ hm.T + r)
    p_angle = solve_discrete_are(f.T, hm[:1].T, q_reg, r[:1, :1])
    k_angle = p_angle @ hm[:1].T / float(hm[0] @ p_angle @ hm[0] + r[0, 0])
    return KalmanModel(f, g, hm, q, r, k_both, k_angle, p_both, m)


class KalmanObserver:
    """The steady-state Kalman filter of one joint; estimates (eta1_hat, eta2_hat, sigma_hat) as the EHGO's.

    The gains' mu is the model's input gain; epsilon and gamma are not used (the noise levels of
    `tuning` take their place). With tuning.tone_rate > 0, sigma_hat = b + r1 of the internal model,
    at the frequency the shadow filter's sigma_hat shows (module docstring).
    """

    gains: JointGains
    model: KalmanModel  # the filter's (with a tone: at grid[_at])
    _shadow: KalmanModel  # the plain model's, whose sigma_hat the tone's frequency comes from
    _models: dict[int, KalmanModel]  # the tone's, by grid index, solved once each

    def __init__(self, gains: JointGains, tuning: KalmanTuning) -> None:
        self.tuning = tuning
        self.tone = tuning.tone_rate > 0.0
        self.grid = tone_grid(tuning.band) if self.tone else np.zeros(0)
        self._estimator = ToneEstimator(tuning.band, tuning.period_s) if self.tone else None
        band = tuning.band
        self._home = grid_index(self.grid, math.sqrt(band.low_hz * band.high_hz)) if self.tone else 0
        self._at = self._home  # the grid point in use
        self._f_seen: float | None = None  # the estimate it was taken for
        self._build(gains)
        self._z = np.zeros(self.model.f.shape[0])
        self._zs = np.zeros(self._shadow.f.shape[0])

    @property
    def x(self) -> Vec:
        """The filter's state; while the gate holds the tone out, the one the shadow's stands for."""
        return self._held(self._zs) if self._held_out else self._z.copy()

    @property
    def f_hz(self) -> float | None:
        """The tone's frequency the gains are at (Hz); None without a tone, or while the gate holds it out."""
        return float(self.grid[self._at]) if self.tone_on else None

    @property
    def tone_on(self) -> bool:
        """Whether the internal model is in (a tone, not held out by the detection gate)."""
        return self._estimator is not None and self._estimator.present

    @property
    def _held_out(self) -> bool:
        """A tone in the model that the gate holds out: the shadow's state stands for the filter's."""
        return self.tone and not self.tone_on

    def estimates(self) -> tuple[float, float, float]:
        if self.tone_on:
            z = self._z
            return float(z[0]), float(z[1]), float(z[2] + z[3])
        z = self._zs if self._held_out else self._z
        return float(z[0]), float(z[1]), float(z[2])

    def set_gains(self, gains: JointGains) -> None:
        """A new mu (the model's input gain): the gains are recomputed (those of the tone's frequencies as the
        estimate reaches them), the state kept. Other gains (the law's) leave the filter as it is."""
        if gains.mu == self.gains.mu:
            self.gains = gains
            return
        self._build(gains)

    def _build(self, gains: JointGains) -> None:
        self.gains = gains
        self._models = {}
        if self.tone:
            self._shadow = kalman_model(gains.mu, self.tuning)
            self.model = self._tone_model(self._at)
        else:
            self.model = self._shadow = kalman_model(gains.mu, self.tuning)

    def warm(self) -> int:
        """Solve the gains of every grid frequency now (a node does so before its loop: each takes a few ms,
        which a wall-clock loop should not spend when the estimate moves); how many were solved."""
        todo = [i for i in range(len(self.grid)) if i not in self._models]
        for i in todo:
            self._tone_model(i)
        return len(todo)

    def _tone_model(self, i: int) -> KalmanModel:
        if i not in self._models:
            self._models[i] = kalman_model(self.gains.mu, self.tuning, 2.0 * math.pi * float(self.grid[i]))
        return self._models[i]

    def reset(self, y: float, speed: float | None = None) -> tuple[float, float, float]:
        """At the measured angle, at the speed read (or rest), with no unknown dynamics (and no tone yet)."""
        v = float(speed) if speed is not None and math.isfinite(speed) else 0.0
        if self._estimator is not None:
            self._estimator.reset()
            self._at, self._f_seen = self._home, None
            self.model = self._tone_model(self._at)
        self._z = self._start(self.model, y, v)
        self._zs = self._start(self._shadow, y, v)
        return self.estimates()

    @staticmethod
    def _start(m: KalmanModel, y: float, v: float) -> Vec:
        z = np.full(m.f.shape[0], v)  # the speed reading's filter and delay line at the speed read
        z[:m.m] = 0.0
        z[0], z[1] = float(y), v
        return z

    def propagate(self, h_ns: int, u: float, y0: float, y1: float, speed: float | None = None
                  ) -> tuple[float, float, float]:
        """Advance over a gap of h_ns (whole periods: the ones missed by prediction alone) and take y1
        and the speed reading; u held. y0 is not used (the filter keeps its own angle)."""
        periods = max(1, round(h_ns * 1e-9 / self.tuning.period_s))
        read = speed if self.tuning.use_speed and speed is not None and math.isfinite(speed) else None
        if self._estimator is None:
            self._z = self._step(self.model, self._z, periods, u, y1, read)
            return self.estimates()
        was_on = self._estimator.present
        if was_on:
            self._z = self._step(self.model, self._z, periods, u, y1, read)
        self._zs = self._step(self._shadow, self._zs, periods, u, y1, read)
        f = self._estimator.push(float(self._zs[2]))
        if f is not None and f != self._f_seen:  # renewed every every_s, not every sample
            self._f_seen = f
            if (i := grid_index(self.grid, f)) != self._at:
                self._at, self.model = i, self._tone_model(i)
        if self._estimator.present and not was_on:  # just let in: from the shadow's state now
            self._z = self._held(self._zs)
        return self.estimates()

    @staticmethod
    def _held(zs: Vec) -> Vec:
        """The internal-model state that the shadow's state stands for: b = its sigma, no tone yet."""
        return np.concatenate([zs[:3], np.zeros(2), zs[3:]])

    @staticmethod
    def _step(m: KalmanModel, z: Vec, periods: int, u: float, y1: float, speed: float | None) -> Vec:
        for _ in range(periods):
            z = m.f @ z + m.g * u
        if speed is not None:
            return z + m.k_both @ (np.array([y1, speed]) - m.h @ z)
        return z + m.k_angle[:, 0] * (y1 - float(m.h[0] @ z))
