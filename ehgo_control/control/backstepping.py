"""The backstepping law of eq. (11) on the estimates, and the saturation of eq. (19)."""

from __future__ import annotations

import math
from typing import Generic, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

F = TypeVar("F", float, NDArray[np.float64])


class LawOutput(NamedTuple, Generic[F]):
    u: F  # Gamma_k before saturation
    e1: F
    e2: F


def backstepping(eta1: F, eta2: F, sigma: F, r1: F, r1_dot: F, r1_ddot: F, alpha1: F, alpha2: F, mu: F) -> LawOutput[F]:
    """Gamma_k of eq. (11), evaluated on the estimates (eta1_hat, eta2_hat, sigma_hat).

    Plain arithmetic: on floats for one joint, or elementwise on arrays of many
    (the batch sweep's (runs, joints) arrays).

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


def saturate_array(u: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.float64]:
    """saturate() elementwise: S sat(u / S) of eq. (19), with S = inf passing u through."""
    return np.maximum(-limit, np.minimum(limit, u))
