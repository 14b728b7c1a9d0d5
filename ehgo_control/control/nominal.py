"""The nominal model of the model-assisted EHGO (Freidovich & Khalil, IEEE TAC 2008): identified, not given.

Per joint k the arm is qdd_k = b_k u_k + phi0_k(q) + sigma_k, where b_k = 1 / mu_k is the input gain
(the motor's torque per unit of u over the inertia's diagonal M_kk) and phi0_k the gravity's
acceleration, -(M^-1 G(q))_k. On the QArm gravity acts in the vertical plane of the shoulder and
the elbow, so phi0_k is linear in the basis (1, sin q2, cos q2, sin(q2 + q3), cos(q2 + q3)) for
any link masses and offsets. sigma then carries only what the model misses.

`fit` identifies b and phi0 by least squares from a recorded run (angles y, commands u, sample
period), in the inverse-dynamics form u = mu qdd + g(q) + friction: speed and acceleration come
from a Savitzky-Golay derivative of y (scipy.signal), as they would on the real arm, and viscous
and Coulomb terms are fitted alongside (qd_k, tanh(qd_k / 0.05)) so that they do not bias the
gravity. They are left out of the model unless asked for (`fit(..., friction=True)`); kept, the
model's phi(q, v) adds their acceleration at a given speed v, the reference's in the controllers (a
feed-forward of the friction that changes sign where the reference turns back).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

Vec = NDArray[np.float64]
BASIS = ("1", "sin q2", "cos q2", "sin(q2+q3)", "cos(q2+q3)")
COULOMB_SPEED = 0.05  # rad/s: the tanh's width standing in for sign(qd) in the fit


def basis(q: Vec) -> Vec:
    """The gravity basis at angles q, (..., 4) -> (..., 5)."""
    q = np.asarray(q, dtype=float)
    a, b = q[..., 1], q[..., 1] + q[..., 2]
    return np.stack([np.ones_like(a), np.sin(a), np.cos(a), np.sin(b), np.cos(b)], axis=-1)


@dataclass(frozen=True)
class NominalModel:
    """b (per joint, the input gain 1 / mu) and theta (joints x BASIS): phi0(q) = theta @ basis(q); with
    friction, viscous (1/s) and coulomb (rad/s^2) per joint: phi(q, v) = phi0(q) + friction(v)."""

    b: tuple[float, ...]
    theta: tuple[tuple[float, ...], ...]
    source: str = ""
    viscous: tuple[float, ...] = ()
    coulomb: tuple[float, ...] = ()

    @property
    def has_friction(self) -> bool:
        return bool(self.coulomb)

    @property
    def mu(self) -> Vec:
        return 1.0 / np.asarray(self.b, dtype=float)

    def phi0(self, q: Vec) -> Vec:
        """The model's gravity acceleration (rad/s^2) at angles q, (..., 4) -> (..., 4)."""
        return basis(q) @ np.asarray(self.theta, dtype=float).T

    def friction(self, v: Vec) -> Vec:
        """The model's friction acceleration at speeds v: -(viscous v + coulomb tanh(v / COULOMB_SPEED)); 0 without."""
        v = np.asarray(v, dtype=float)
        if not self.has_friction:
            return np.zeros_like(v)
        return -(np.asarray(self.viscous) * v + np.asarray(self.coulomb) * np.tanh(v / COULOMB_SPEED))

    def phi(self, q: Vec, v: Vec) -> Vec:
        """phi0(q) plus the friction at speeds v (the reference's, in the controllers)."""
        return self.phi0(q) + self.friction(v) if self.has_friction else self.phi0(q)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"b": list(self.b), "basis": list(BASIS), "theta": [list(r) for r in self.theta]}
        if self.has_friction:
            out.update(viscous=list(self.viscous), coulomb=list(self.coulomb), coulomb_speed=COULOMB_SPEED)
        out["source"] = self.source
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NominalModel:
        b = tuple(float(v) for v in d["b"])
        theta = tuple(tuple(float(v) for v in row) for row in d["theta"])
        if len(theta) != len(b) or any(len(r) != len(BASIS) for r in theta):
            raise ValueError(f"nominal model: theta must be {len(b)} rows of {len(BASIS)} ({', '.join(BASIS)})")
        if not all(np.isfinite(b)) or min(b) <= 0.0:
            raise ValueError(f"nominal model: every b must be finite and > 0, got {list(b)}")
        viscous = tuple(float(v) for v in d.get("viscous") or ())
        coulomb = tuple(float(v) for v in d.get("coulomb") or ())
        if (viscous or coulomb) and not (len(viscous) == len(coulomb) == len(b)
                                         and all(np.isfinite(viscous)) and all(np.isfinite(coulomb))):
            raise ValueError(f"nominal model: viscous and coulomb must be {len(b)} finite values each, or absent")
        if coulomb and float(d.get("coulomb_speed", COULOMB_SPEED)) != COULOMB_SPEED:
            raise ValueError(f"nominal model: coulomb_speed must be {COULOMB_SPEED} rad/s (the fit's tanh width)")
        return cls(b, theta, str(d.get("source", "")), viscous, coulomb)


def load(path: Path | str) -> NominalModel:
    """A nominal model from its YAML file (what `scripts/identify` writes)."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
        return NominalModel.from_dict(raw)
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise ValueError(f"nominal model {path}: {exc}".splitlines()[0]) from None


@dataclass(frozen=True)
class Fit:
    """The identified model and how well it explains the run (per joint)."""

    model: NominalModel
    r2: Vec  # share of u's variance the fit explains (all its terms)
    residual_rms: Vec  # in u: what the fit leaves
    sigma_rms: Vec  # rad/s^2: sigma under the configured mu (what the paper's EHGO must estimate)
    mismatch_rms: Vec  # rad/s^2: sigma under the model (what the model-assisted EHGO must estimate)
    samples: int


def derivatives(y: Vec, period_s: float, window_s: float = 0.1) -> tuple[Vec, Vec]:
    """Speed and acceleration of sampled angles y (samples x joints), Savitzky-Golay (cubic, `window_s`)."""
    from scipy.signal import savgol_filter  # 1.5 s to import: only where a model is identified, not in every node

    n = max(5, round(window_s / period_s) | 1)
    qd = savgol_filter(y, n, 3, deriv=1, delta=period_s, axis=0)
    qdd = savgol_filter(y, n, 3, deriv=2, delta=period_s, axis=0)
    return qd, qdd


def fit(y: Vec, u: Vec, period_s: float, mu: Vec, skip_s: float = 1.0, source: str = "",
        friction: bool = False) -> Fit:
    """Least squares in the inverse-dynamics form, joint by joint: u_k on (qdd_k, the gravity basis, qd_k,
    tanh(qd_k / COULOMB_SPEED)), so that u_k = mu_k qdd_k + g_k(q) + friction; then b = 1 / mu_k and
    phi0_k = -g_k / mu_k. The form of robot identification (the torque linear in the parameters): u is
    exact, qdd is the smoothed derivative, and the controller's feedback does not bias it as it would
    a fit of qdd on u (a controller holding the arm sends a u that follows the gravity terms).

    y, u: (samples, 4) angles and the commands applied over each period. The first `skip_s` and the
    filter's edges are left out. mu: the configured input gains, for the sigma it is compared with.
    friction: keep the fitted viscous and Coulomb terms in the model (viscous_k = c_v / mu_k, coulomb_k =
    c_c / mu_k, the accelerations of friction(v)); the mismatch is then what phi(y, qd) leaves.
    """
    y, u = np.asarray(y, dtype=float), np.asarray(u, dtype=float)
    qd, qdd = derivatives(y, period_s)
    edge = max(round(skip_s / period_s), 50)
    sel = slice(edge, len(y) - 50)
    g = basis(y[sel])
    nb = len(BASIS)
    b, theta, r2, res, sig, mis, visc, coul = [], [], [], [], [], [], [], []
    for k in range(y.shape[1]):
        a = np.column_stack([qdd[sel, k], g, qd[sel, k], np.tanh(qd[sel, k] / COULOMB_SPEED)])
        coef, *_ = np.linalg.lstsq(a, u[sel, k], rcond=None)
        left = u[sel, k] - a @ coef
        mu_k = float(coef[0])
        b.append(1.0 / mu_k)
        theta.append(tuple(float(-c / mu_k) for c in coef[1:1 + nb]))
        visc.append(float(coef[1 + nb] / mu_k))
        coul.append(float(coef[2 + nb] / mu_k))
        r2.append(1.0 - float(np.var(left)) / max(float(np.var(u[sel, k])), 1e-300))
        res.append(float(np.sqrt(np.mean(left**2))))
        acc = qdd[sel, k]
        sig.append(float(np.sqrt(np.mean((acc - u[sel, k] / mu[k]) ** 2))))
        modelled = u[sel, k] / mu_k + g @ np.array(theta[-1])
        if friction:
            modelled = modelled - visc[-1] * qd[sel, k] - coul[-1] * np.tanh(qd[sel, k] / COULOMB_SPEED)
        mis.append(float(np.sqrt(np.mean((acc - modelled) ** 2))))
    model = (NominalModel(tuple(b), tuple(theta), source, tuple(visc), tuple(coul)) if friction
             else NominalModel(tuple(b), tuple(theta), source))
    return Fit(model, np.array(r2), np.array(res), np.array(sig), np.array(mis), int(g.shape[0]))
