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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from ehgo_control.control.gains import JointGains

Vec = NDArray[np.float64]
HOLDS = ("zoh", "foh")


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


def discretise(gains: JointGains, h: float, hold: str = "zoh") -> Discretisation:
    """Exact discretisation of eqs. (16)-(18) over a gap of h seconds."""
    if h <= 0.0:
        raise ValueError(f"sample gap must be > 0, got {h}")
    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {HOLDS}, got {hold!r}")
    eps = gains.epsilon
    g1, g2, g3 = gains.gamma
    lam = np.array([[-g1, 1.0, 0.0], [-g2, 0.0, 1.0], [-g3, 0.0, 0.0]])
    by = np.array([g1, g2, g3]) / eps
    bu = np.array([0.0, eps / gains.mu, 0.0])
    # Van Loan block: states (zeta, u, y0, ramp) with ramp' = 1/h, so ramp(h) = 1.
    big = np.zeros((7, 7))
    big[:3, :3] = lam / eps
    big[:3, 3] = bu
    big[:3, 4] = by
    big[:3, 5] = by
    big[5, 6] = 1.0 / h
    phi = expm(big * h)
    scale = np.array([1.0, eps, eps * eps])  # zeta = scale * x
    ad = phi[:3, :3] * scale[None, :] / scale[:, None]
    gu = phi[:3, 3] / scale
    gy = phi[:3, 4] / scale
    # phi[:3, 6] is the response to y ramping from 0 to 1 over the gap.
    g_ramp = phi[:3, 6] / scale if hold == "foh" else np.zeros(3)
    return Discretisation(ad, gu, gy, g_ramp)


class Ehgo:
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

    def set_gains(self, gains: JointGains) -> None:
        """Swap the gains; the state is kept, the discretisations are recomputed."""
        self.gains = gains
        self._cache.clear()

    def reset(self, y: float) -> tuple[float, float, float]:
        """Start at the measured angle, at rest, with no unknown dynamics."""
        self._x = (float(y), 0.0, 0.0)
        return self._x

    def _disc(self, h_ns: int) -> tuple[tuple[float, ...], ...]:
        d = self._cache.get(h_ns)
        if d is None:
            if len(self._cache) > 64:
                self._cache.clear()
            m = discretise(self.gains, h_ns * 1e-9, self.hold)
            d = tuple(tuple(float(v) for v in row) for row in (*m.ad, m.gu, m.gy, m.g1))
            self._cache[h_ns] = d
        return d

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
