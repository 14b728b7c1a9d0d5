"""Per-joint gains of the backstepping law (eq. 11), the EHGO (eqs. 16-18) and eq. 19, parsed and
checked from the flat `<joint>.<gain>` values of a params file (e.g. base_joint.alpha1)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qarm_ros.interface import ARM_JOINTS

# The paper's M_o = diag(mu) (eq. 2) as derived for the twin, and S of eq. 19 per joint
# (config/ehgo_tuned.yaml documents both; a params file overrides).
DEFAULT_MU: tuple[float, ...] = (0.3822, 0.4858, 0.2167, 0.0504)
DEFAULT_SATURATION: tuple[float, ...] = (15.0, 15.0, 7.0, 4.0)


class GainError(ValueError):
    """A gain that breaks an assumption of the paper; the message names joint and parameter."""


@dataclass(frozen=True)
class JointGains:
    """Gains of one joint k.

    alpha1, alpha2: backstepping gains alpha_k1, alpha_k2 (eq. 11), > 0.
    epsilon: the observer's small parameter epsilon_k (eqs. 16-18), > 0.
    gamma1..3: observer coefficients; s^3 + gamma1 s^2 + gamma2 s + gamma3 must be Hurwitz.
    mu: the constant mu_k of M_o = diag(mu) (eq. 2), > 0.
    saturation: S_k of eq. 19, > 0 (inf disables the saturation).
    """

    alpha1: float
    alpha2: float
    epsilon: float
    gamma1: float
    gamma2: float
    gamma3: float
    mu: float
    saturation: float

    @property
    def gamma(self) -> tuple[float, float, float]:
        return (self.gamma1, self.gamma2, self.gamma3)

    def validated(self, joint: str, changed: tuple[str, ...] = ()) -> JointGains:
        """Return self, or raise GainError naming `joint` and the offending parameter.

        A condition on several gains (Hurwitz: gamma1 gamma2 > gamma3) names the one of
        `changed` (the gains just set) that it involves, else gamma2.
        """
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or math.isnan(value):
                raise GainError(f"{joint}.{f.name} must be a number, got {value!r}")
            if f.name != "saturation" and math.isinf(value):
                raise GainError(f"{joint}.{f.name} must be finite, got {value}")
        for name in ("alpha1", "alpha2", "epsilon", "mu", "saturation"):
            if getattr(self, name) <= 0.0:
                raise GainError(f"{joint}.{name} must be > 0, got {getattr(self, name)}")
        g1, g2, g3 = self.gamma
        if g1 <= 0.0:
            raise GainError(f"{joint}.gamma1 must be > 0 for a Hurwitz observer polynomial, got {g1}")
        if g3 <= 0.0:
            raise GainError(f"{joint}.gamma3 must be > 0 for a Hurwitz observer polynomial, got {g3}")
        if g1 * g2 <= g3:
            name = next((n for n in changed if n in ("gamma1", "gamma2", "gamma3")), "gamma2")
            raise GainError(
                f"{joint}.{name}: s^3 + {g1} s^2 + {g2} s + {g3} is not Hurwitz (needs gamma1*gamma2 > gamma3)"
            )
        return self

    def with_values(self, **changes: float) -> JointGains:
        return replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, joint: str, values: Mapping[str, Any], changed: tuple[str, ...] = ()) -> JointGains:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise GainError(f"{joint}: unknown gain(s) {unknown}; known: {sorted(names)}")
        missing = sorted(names - set(values))
        if missing:
            raise GainError(f"{joint}: missing gain(s) {missing}")
        try:
            converted = {k: float(v) for k, v in values.items()}
        except (TypeError, ValueError) as exc:
            raise GainError(f"{joint}: gains must be numbers ({exc})") from None
        return cls(**converted).validated(joint, changed)


GAIN_NAMES: tuple[str, ...] = tuple(f.name for f in fields(JointGains))


class GainSet(tuple[JointGains, ...]):
    """Every joint's gains, in joint order, with the per-joint arrays the maths uses."""

    @property
    def mu(self) -> NDArray[np.float64]:
        """mu_k of M_o = diag(mu) (eq. 2), per joint."""
        return np.array([g.mu for g in self], dtype=float)

    @property
    def saturation(self) -> NDArray[np.float64]:
        """S_k of eq. 19, per joint."""
        return np.array([g.saturation for g in self], dtype=float)

    def replaced(self, joint: int, gains: JointGains) -> GainSet:
        return GainSet(gains if k == joint else g for k, g in enumerate(self))


DEFAULT_GAINS = GainSet(JointGains(30.0, 30.0, 1.0 / 150.0, 3.0, 3.0, 1.0, mu, s)
                        for mu, s in zip(DEFAULT_MU, DEFAULT_SATURATION, strict=True))


def default_values(joints: Sequence[str] = ARM_JOINTS) -> dict[str, float]:
    """The flat `<joint>.<gain>` defaults (those of config/ehgo_tuned.yaml)."""
    return {f"{j}.{name}": value for j, g in zip(joints, DEFAULT_GAINS, strict=True)
            for name, value in g.as_dict().items()}


def mu_of(values: Mapping[str, Any], joints: Sequence[str] = ARM_JOINTS) -> NDArray[np.float64]:
    """mu_k of M_o = diag(mu) (eq. 2) per joint, from flat `<joint>.mu` values (KeyError if one is absent)."""
    return np.array([float(values[f"{j}.mu"]) for j in joints], dtype=float)


def joint_values(values: Mapping[str, Any], joint: str, names: Iterable[str] = GAIN_NAMES) -> dict[str, Any]:
    return {g: values[f"{joint}.{g}"] for g in names}


def gains_from(values: Mapping[str, Any], joints: Sequence[str] = ARM_JOINTS) -> GainSet:
    """Build and validate every joint's gains from flat `<joint>.<gain>` values."""
    return GainSet(JointGains.from_mapping(j, joint_values(values, j)) for j in joints)


def touched(names: Iterable[str], joint: str) -> tuple[str, ...]:
    """The gain names of `joint` among parameter names (`<joint>.<gain>`)."""
    return tuple(n.split(".", 1)[1] for n in names if n.startswith(f"{joint}."))


def changed_joints(values: Mapping[str, Any], names: Iterable[str],
                   joints: Sequence[str] = ARM_JOINTS) -> dict[int, JointGains]:
    """Validated new gains for each joint that a parameter change touches."""
    names = list(names)
    out: dict[int, JointGains] = {}
    for k, joint in enumerate(joints):
        changed = touched(names, joint)
        if changed:
            out[k] = JointGains.from_mapping(joint, joint_values(values, joint), changed)
    return out


def observer_poles(gains: JointGains) -> list[complex]:
    """Continuous poles of the EHGO error dynamics: roots of s^3 + g1 s^2 + g2 s + g3, over epsilon."""
    return [complex(r) / gains.epsilon for r in np.roots([1.0, *gains.gamma])]
