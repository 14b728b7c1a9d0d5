"""The backstepping law of eq. (11) on the estimates, and the saturation of eq. (19)."""

from __future__ import annotations

import math
from typing import NamedTuple


class LawOutput(NamedTuple):
    u: float  # Gamma_k before saturation
    e1: float
    e2: float


def backstepping(
    eta1: float, eta2: float, sigma: float, r1: float, r1_dot: float, r1_ddot: float,
    alpha1: float, alpha2: float, mu: float,
) -> LawOutput:
    """Gamma_k of eq. (11), evaluated on the estimates (eta1_hat, eta2_hat, sigma_hat).

    e1 = eta1 - r1, r2 = -alpha1 e1 + r1_dot, e2 = eta2 - r2,
    r2_dot = -alpha1 (eta2 - r1_dot) + r1_ddot, u = mu (-alpha2 e2 - e1 + r2_dot - sigma).
    """
    e1 = eta1 - r1
    r2 = -alpha1 * e1 + r1_dot
    e2 = eta2 - r2
    r2_dot = -alpha1 * (eta2 - r1_dot) + r1_ddot
    return LawOutput(mu * (-alpha2 * e2 - e1 + r2_dot - sigma), e1, e2)


def saturate(u: float, limit: float) -> float:
    """S sat(u / S) of eq. (19): u clipped to [-S, S]; S = inf passes u through."""
    if math.isinf(limit):
        return u
    return max(-limit, min(limit, u))
