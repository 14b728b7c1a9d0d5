"""Two figures that make a comparison of controllers fair: bandwidth and noise sensitivity.

Both are measured on one joint's nominal model, the double integrator mu qdd = u + d,
sampled at the controller's rate with the discrete controller itself (no linearisation):

- disturbance-rejection bandwidth: the highest frequency at which a sinusoidal input
  disturbance is still attenuated to 1/sqrt(2) of its open-loop effect (|e| omega^2 / |d|);
- noise sensitivity: RMS of u per rad RMS of white measurement noise on y.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from ehgo_control.control.types import Reference

H = 0.002
NS = 2_000_000


def _simulate(ctl: Any, mu: float, steps: int, d: Callable[[float], float], noise: float = 0.0,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = qd = 0.0
    ref = Reference.hold([0.0])
    es, us = np.zeros(steps), np.zeros(steps)
    for k in range(steps):
        y = q + (rng.normal(0.0, noise) if noise else 0.0)
        u = float(ctl.step(k * NS, [y], ref).u[0])
        acc = u / mu + d(k * H)  # held over the sample: exact for the double integrator
        q += qd * H + 0.5 * acc * H * H
        qd += acc * H
        es[k], us[k] = q, u
    return es, us


def _sine(w: float, t: float) -> float:
    return float(np.sin(w * t))


def rejection_bandwidth(make: Callable[[], Any], mu: float, freqs: np.ndarray | None = None) -> float:
    """rad/s; `make()` builds a fresh single-joint controller."""
    freqs = np.logspace(0.0, 2.7, 28) if freqs is None else freqs
    ratio = []
    for w in freqs:
        periods = 6
        steps = int(max(1.0, periods * 2 * np.pi / w) / H)
        e, _u = _simulate(make(), mu, steps, functools.partial(_sine, float(w)))
        tail = e[steps // 2:]
        ratio.append(0.5 * (tail.max() - tail.min()) * w * w)
    ratio_a = np.array(ratio)
    above = np.nonzero(ratio_a > 1.0 / np.sqrt(2.0))[0]
    if len(above) == 0:
        return float(freqs[-1])
    i = int(above[0])
    if i == 0:
        return float(freqs[0])
    # log-linear interpolation of the crossing
    x0, x1 = np.log(freqs[i - 1]), np.log(freqs[i])
    y0, y1 = ratio_a[i - 1], ratio_a[i]
    return float(np.exp(x0 + (1.0 / np.sqrt(2.0) - y0) * (x1 - x0) / (y1 - y0)))


def noise_sensitivity(make: Callable[[], Any], mu: float, noise: float = 1.5e-3) -> float:
    """RMS of u per rad RMS of white noise on y (after the start-up transient)."""
    _e, u = _simulate(make(), mu, 3000, lambda t: 0.0, noise=noise, seed=1)
    return float(np.sqrt(np.mean(u[1000:] ** 2)) / noise)


def figures(make: Callable[[], Any], mu: float) -> dict[str, float]:
    return {"bandwidth_rad_s": rejection_bandwidth(make, mu), "noise_u_per_rad": noise_sensitivity(make, mu)}
