"""Extended high-gain observer of eqs. (16)-(18), discretised exactly.

Per joint k, with y_k the measured angle and u_k the control signal actually sent:
    d/dt eta1_hat  = eta2_hat + (gamma1 / eps) (y - eta1_hat)                 (16)
    d/dt eta2_hat  = u / mu + sigma_hat + (gamma2 / eps^2) (y - eta1_hat)     (17)
    d/dt sigma_hat = (gamma3 / eps^3) (y - eta1_hat)                          (18)
This is linear, x_dot = F x + b_u u + b_y y, so it is propagated over a sample gap h
with the matrix exponential: u is held (zero-order hold, as the servo bus holds it)
and y either held ("zoh") or interpolated linearly between samples ("foh"). F is
Hurwitz, so the discrete observer is stable for every eps > 0 and every h > 0, where
forward Euler is not (h gamma1 / eps > 2 diverges).

The exponential is taken in the scaled coordinates zeta = (eta1, eps eta2, eps^2 sigma),
where F becomes Lambda / eps (eq. 21), which keeps it well conditioned for small eps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.gains import JointGains

Vec = NDArray[np.float64]
HOLDS = ("zoh", "foh")
WARM_GAPS = 10  # the sample gaps (in periods) a node solves before its loop starts (GapCache.warm)
CASCADE_RATIO = 2.0  # the cascade ESO's level 2 bandwidth over level 1's (Łakomy & Madonski's default)


def sigma_of(qdd: Vec, u: Vec, mu: Vec) -> Vec:
    """The lumped uncertainty the observer estimates, sigma = qdd - u / mu (eq. 3), from the truth."""
    return np.asarray(qdd, dtype=float) - np.asarray(u, dtype=float) / np.asarray(mu, dtype=float)


@dataclass(frozen=True)
class Discretisation:
    """x+ = ad x + gu u + gy y0 + g1 (y1 - y0) over one gap (g1 is zero for zoh)."""

    ad: Vec
    gu: Vec
    gy: Vec
    g1: Vec


def exact_discretisation(f: Vec, bu: Vec, by: Vec, scale: Vec, h: float, hold: str = "zoh") -> Discretisation:
    """Exact discretisation over a gap of h seconds of the linear observer x' = F x + bu u + by y, given in
    scaled coordinates zeta = scale * x (f, bu, by there; scaling keeps a high-gain F well conditioned):
    u held, y held (zoh) or linear between its samples (foh). Returned in x's coordinates."""
    if h <= 0.0:
        raise ValueError(f"sample gap must be > 0, got {h}")
    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {HOLDS}, got {hold!r}")
    from scipy.linalg import expm  # scipy.linalg (0.3 s): loaded by the first discretisation, not by the analysis

    n = len(scale)
    # Van Loan block: states (zeta, u, y0, ramp) with ramp' = 1/h, so ramp(h) = 1.
    big = np.zeros((n + 4, n + 4))
    big[:n, :n] = f
    big[:n, n] = bu
    big[:n, n + 1] = by
    big[:n, n + 2] = by
    big[n + 2, n + 3] = 1.0 / h
    phi = expm(big * h)
    ad = phi[:n, :n] * scale[None, :] / scale[:, None]
    gu = phi[:n, n] / scale
    gy = phi[:n, n + 1] / scale
    # phi[:n, n + 3] is the response to y ramping from 0 to 1 over the gap.
    g_ramp = phi[:n, n + 3] / scale if hold == "foh" else np.zeros(n)
    return Discretisation(ad, gu, gy, g_ramp)


def _level(gains: JointGains) -> tuple[Vec, Vec, Vec]:
    """One EHGO (16)-(18) in its scaled coordinates (eq. 21): Lambda / eps, and the u and y inputs."""
    eps = gains.epsilon
    g1, g2, g3 = gains.gamma
    lam = np.array([[-g1, 1.0, 0.0], [-g2, 0.0, 1.0], [-g3, 0.0, 0.0]])
    return lam / eps, np.array([0.0, eps / gains.mu, 0.0]), np.array([g1, g2, g3]) / eps


def discretise(gains: JointGains, h: float, hold: str = "zoh") -> Discretisation:
    """Exact discretisation of eqs. (16)-(18) over a gap of h seconds."""
    f, bu, by = _level(gains)
    eps = gains.epsilon
    return exact_discretisation(f, bu, by, np.array([1.0, eps, eps * eps]), h, hold)


def cascade_discretise(gains: JointGains, ratio: float, h: float, hold: str = "zoh") -> Discretisation:
    """Exact discretisation of the two-level cascade ESO (CascadeEso) over a gap of h seconds.

    Level 1 is the EHGO (16)-(18) on y with `gains`; level 2 the same observer at epsilon / ratio (its
    bandwidth `ratio` times level 1's), measuring level 1's eta1_hat and fed with u / mu + level 1's
    sigma_hat. State x = (level 1's eta1, eta2, sigma, level 2's eta1, eta2, sigma).
    """
    if not ratio > 0:
        raise ValueError(f"cascade_ratio must be > 0, got {ratio}")
    second = replace(gains, epsilon=gains.epsilon / ratio)
    e1, e2 = gains.epsilon, second.epsilon
    scale = np.array([1.0, e1, e1 * e1, 1.0, e2, e2 * e2])
    f1, bu1, by1 = _level(gains)
    f2, bu2, by2 = _level(second)
    f = np.zeros((6, 6))
    f[:3, :3] = f1
    f[3:, 3:] = f2
    f[3:, 0] = by2  # level 2 measures level 1's eta1_hat
    f[4, 2] = e2 / (e1 * e1)  # level 1's sigma_hat drives level 2's eta2 (scaled: e2 x2 <- e1^2 x2)
    return exact_discretisation(f, np.concatenate([bu1, bu2]), np.concatenate([by1, np.zeros(3)]), scale, h, hold)


class GapCache:
    """An observer's exact discretisations by sample gap (ns), each solved once (at most 64 kept)."""

    _cache: dict[int, tuple[tuple[float, ...], ...]]

    def _solve(self, h: float) -> Discretisation:
        raise NotImplementedError

    def _disc(self, h_ns: int) -> tuple[tuple[float, ...], ...]:
        d = self._cache.get(h_ns)
        if d is None:
            if len(self._cache) > 64:
                self._cache.clear()
            m = self._solve(h_ns * 1e-9)
            d = tuple(tuple(float(v) for v in row) for row in (*m.ad, m.gu, m.gy, m.g1))
            self._cache[h_ns] = d
        return d

    def warm(self, period_ns: int, gaps: int = WARM_GAPS) -> int:
        """Solve the gaps of 1..`gaps` periods now, before a wall-clock loop skips a period and needs one (the
        first also imports scipy.linalg: 0.3 s or more, which a running loop cannot spare); how many were new."""
        new = [k * period_ns for k in range(1, gaps + 1) if k * period_ns not in self._cache]
        for h_ns in new:
            self._disc(h_ns)
        return len(new)


class Ehgo(GapCache):
    """The EHGO of one joint: state (eta1_hat, eta2_hat, sigma_hat).

    The per-sample update runs on plain floats (a 3x3 product is cheaper than numpy's call
    overhead); `x` gives the state as an array.
    """

    def __init__(self, gains: JointGains, hold: str = "zoh") -> None:
        self.gains = gains
        self.hold = hold
        self._cache: dict[int, tuple[tuple[float, ...], ...]] = {}
        self._x = (0.0, 0.0, 0.0)

    @property
    def x(self) -> Vec:
        return np.array(self._x)

    @x.setter
    def x(self, value: Vec) -> None:
        self._x = (float(value[0]), float(value[1]), float(value[2]))

    def estimates(self) -> tuple[float, float, float]:
        """(eta1_hat, eta2_hat, sigma_hat): the state itself."""
        return self._x

    def set_gains(self, gains: JointGains) -> None:
        """Swap the gains; the state is kept, the discretisations are recomputed."""
        self.gains = gains
        self._cache.clear()

    def reset(self, y: float) -> tuple[float, float, float]:
        """Start at the measured angle, at rest, with no unknown dynamics."""
        self._x = (float(y), 0.0, 0.0)
        return self._x

    def _solve(self, h: float) -> Discretisation:
        return discretise(self.gains, h, self.hold)

    def propagate(self, h_ns: int, u: float, y0: float, y1: float) -> tuple[float, float, float]:
        """Advance the estimate over a gap of h_ns nanoseconds; u held, y from y0 to y1."""
        a0, a1, a2, gu, gy, g1 = self._disc(h_ns)
        x0, x1, x2 = self._x
        dy = y1 - y0
        self._x = (
            a0[0] * x0 + a0[1] * x1 + a0[2] * x2 + gu[0] * u + gy[0] * y0 + g1[0] * dy,
            a1[0] * x0 + a1[1] * x1 + a1[2] * x2 + gu[1] * u + gy[1] * y0 + g1[1] * dy,
            a2[0] * x0 + a2[1] * x1 + a2[2] * x2 + gu[2] * u + gy[2] * y0 + g1[2] * dy,
        )
        return self._x


class CascadeEso(GapCache):
    """The cascade extended state observer of one joint, two levels (Łakomy & Madonski, "Cascade extended
    state observer for active disturbance rejection control applications under measurement noise", ISA
    Transactions 109, 2021; their code's default of level 2 at twice level 1's bandwidth).

    Level 1 is eqs. (16)-(18) on y at the joint's epsilon: it filters the noise. Level 2, at
    epsilon / ratio, observes level 1's eta1_hat with u / mu + level 1's sigma_hat as its known input,
    and estimates what level 1's sigma_hat misses. The estimates are level 2's eta1_hat and eta2_hat,
    and sigma_hat = the sum of both levels' (as in the authors' code). Discretised exactly
    (cascade_discretise). Same interface as Ehgo: reset and propagate return (eta1, eta2, sigma).
    """

    def __init__(self, gains: JointGains, ratio: float = CASCADE_RATIO, hold: str = "zoh") -> None:
        self.gains = gains
        self.ratio = ratio
        self.hold = hold
        self._cache: dict[int, tuple[tuple[float, ...], ...]] = {}
        self._x = [0.0] * 6
        cascade_discretise(gains, ratio, 0.002, hold)  # refuse a bad ratio now

    @property
    def x(self) -> Vec:
        """Both levels' states."""
        return np.array(self._x)

    def estimates(self) -> tuple[float, float, float]:
        """(eta1_hat, eta2_hat, sigma_hat): level 2's angle and speed, both levels' sigma_hat."""
        x = self._x
        return (x[3], x[4], x[2] + x[5])

    def set_gains(self, gains: JointGains) -> None:
        """Swap level 1's gains (level 2 follows at epsilon / ratio); the state is kept."""
        self.gains = gains
        self._cache.clear()

    def reset(self, y: float) -> tuple[float, float, float]:
        """Both levels at the measured angle, at rest, with no unknown dynamics."""
        self._x = [float(y), 0.0, 0.0, float(y), 0.0, 0.0]
        return self.estimates()

    def _solve(self, h: float) -> Discretisation:
        return cascade_discretise(self.gains, self.ratio, h, self.hold)

    def propagate(self, h_ns: int, u: float, y0: float, y1: float) -> tuple[float, float, float]:
        """Advance both levels over a gap of h_ns nanoseconds; u held, y from y0 to y1."""
        d = self._disc(h_ns)
        gu, gy, g1 = d[6], d[7], d[8]
        x, dy = self._x, y1 - y0
        self._x = [sum(a * b for a, b in zip(d[i], x, strict=True)) + gu[i] * u + gy[i] * y0 + g1[i] * dy
                   for i in range(6)]
        return self.estimates()
