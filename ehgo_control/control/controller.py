"""Output-feedback controller of the paper for n joints: EHGO (16)-(18) + law (11) + sat (19).

The controller sees only the measured angles y_k, their time stamps and the reference
(r1, r1_dot, r1_ddot). Each joint is independent (decentralised), as in the paper.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ehgo_control.control.backstepping import backstepping, saturate, saturate_array
from ehgo_control.control.gains import JointGains, changed_joints
from ehgo_control.control.kalman import KalmanObserver, KalmanTuning
from ehgo_control.control.nominal import NominalModel
from ehgo_control.control.observer import CASCADE_RATIO, CascadeEso, Ehgo, discretise
from ehgo_control.control.types import Angles, ControlStep, Reference, Vec

MODES = ("ehgo", "no_sigma", "cascade", "model", "kalman")  # cascade: the law (11) on the cascade ESO's
# estimates; model: the model-assisted EHGO (a nominal model in the observer and the law, control.nominal);
# kalman: the law (11) on a steady-state Kalman filter that fuses the speed reading (control.kalman)
NOMINAL_MODES = ("model", "kalman")  # kalman with a nominal model: the same phi0 and b in its extended model
BANK_MODES = ("ehgo", "no_sigma")  # what EhgoBank steps, vectorised
MAX_GAP_NS = 500_000_000  # a silence longer than this restarts the observer
WARM_PERIOD_NS = 2_000_000  # the QArm's 500 Hz period: what warm() solves ahead for


def bridged_states(h_ns: int, period_ns: int) -> int:
    """States missing between two samples h_ns apart (lost on a link, or never sent), which the
    observers bridge: they propagate their model over the whole interval (the exact discretisation
    of eqs. 16-18 for h, the command held as the arm holds it) before taking the next measurement."""
    if period_ns <= 0 or h_ns <= 0 or h_ns > MAX_GAP_NS:
        return 0
    return max(0, round(h_ns / period_ns) - 1)


class EhgoController:
    """The decentralised controller; `mode='no_sigma'` forces sigma_hat to 0 in eq. (11); `mode='cascade'`
    estimates with the two-level cascade ESO (observer.CascadeEso, level 2 at `cascade_ratio` times level
    1's bandwidth) in place of the EHGO.

    `mode='model'`, the model-assisted EHGO (Freidovich & Khalil 2008) on `nominal`: eq. (17) becomes
    eta2_hat' = b u + phi0(y) + sigma_hat + ..., with b = 1 / mu the model's input gain and phi0 its gravity
    (held over the period, as u); eq. (11) subtracts sigma_hat + phi0(y). sigma_hat then carries only
    the model's mismatch. The model's mu replaces the gains' mu, in the observer and the law.

    `mode='kalman'`: eq. (11) on the estimates of a steady-state Kalman filter per joint
    (kalman.KalmanObserver, one KalmanTuning per joint) that takes the servo's speed reading beside
    the angle (`step(..., speed=...)`; `uses_speed` says whether it wants it). Given `nominal` (the node's
    kalman_nominal), the filter's model and the law take the model's b and phi as mode model does.

    The model's phi is phi0(y) plus, where the model has friction (control.nominal), its friction at the
    reference's speed r1_dot: a feed-forward that turns with the reference, known before the arm moves.
    """

    def __init__(self, gains: Sequence[JointGains], hold: str = "zoh", mode: str = "ehgo",
                 cascade_ratio: float = CASCADE_RATIO, nominal: NominalModel | None = None,
                 kalman: Sequence[KalmanTuning] | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if mode == "kalman":
            kalman = list(kalman) if kalman is not None else [KalmanTuning()] * len(gains)
            if len(kalman) != len(gains):
                raise ValueError(f"mode kalman needs one tuning per joint ({len(gains)}), got {len(kalman)}")
        if mode == "model" and nominal is None:
            raise ValueError("mode 'model' needs a nominal model")
        if nominal is not None and mode not in NOMINAL_MODES:
            raise ValueError(f"a nominal model is for modes {NOMINAL_MODES}, not {mode!r}")
        if nominal is not None:
            if len(nominal.b) != len(gains):
                raise ValueError(f"the nominal model has {len(nominal.b)} joints, the gains {len(gains)}")
            gains = [replace(g, mu=float(m)) for g, m in zip(gains, nominal.mu, strict=True)]
        self.nominal = nominal
        self._phi_prev: list[float] = [0.0] * len(gains)
        self.gains = list(gains)
        self.mode = mode
        self.observers: list[Ehgo | CascadeEso | KalmanObserver]
        if mode == "cascade":
            self.observers = [CascadeEso(g, cascade_ratio, hold) for g in self.gains]
        elif mode == "kalman":
            self.observers = [KalmanObserver(g, t) for g, t in zip(self.gains, kalman or (), strict=True)]
        else:
            self.observers = [Ehgo(g, hold) for g in self.gains]
        self.uses_speed = mode == "kalman" and any(t.use_speed for t in kalman or ())
        self.n = len(self.gains)
        self._last: ControlStep | None = None
        self._y_prev: list[float] = [0.0] * self.n
        self._u_prev: list[float] = [0.0] * self.n
        self.restarts = 0

    def set_gains(self, joint: int, gains: JointGains) -> None:
        """Apply new gains to one joint, between two samples (mode model: mu stays the model's)."""
        if self.nominal is not None:
            gains = replace(gains, mu=float(self.nominal.mu[joint]))
        self.gains[joint] = gains
        self.observers[joint].set_gains(gains)

    def update_gains(self, values: Mapping[str, Any], names: Sequence[str]) -> None:
        """Apply the flat `<joint>.<gain>` values of the joints that `names` touch (GainError if bad)."""
        for k, g in changed_joints(values, names).items():
            self.set_gains(k, g)

    def reset(self) -> None:
        self._last = None

    def warm(self, period_ns: int = WARM_PERIOD_NS) -> int:
        """Solve ahead what a running loop would otherwise stop to solve: every internal-model filter's gains
        (KalmanObserver.warm), every other observer's discretisations over skipped periods (GapCache.warm);
        how many were solved."""
        return sum(o.warm() if isinstance(o, KalmanObserver) else o.warm(period_ns) for o in self.observers)

    def tone_hz(self) -> list[float | None]:
        """Per joint, the disturbance frequency its internal-model filter is at (Hz); None without one."""
        return [o.f_hz if isinstance(o, KalmanObserver) else None for o in self.observers]

    def step(self, stamp_ns: int, y: Angles, ref: Reference, speed: Angles | None = None) -> ControlStep:
        """One sample: propagate the observers to `stamp_ns`, then evaluate (11) and (19).

        A repeated stamp returns the previous output unchanged; a stamp that goes back in
        time (a sim reset) or a gap over MAX_GAP_NS restarts the observers at y. `speed`, the
        speed reading of each joint (rad/s, NaN where absent), is used in mode kalman only.
        """
        last = self._last
        if last is not None and stamp_ns == last.stamp_ns:
            return last
        restart = last is None or stamp_ns < last.stamp_ns or stamp_ns - last.stamp_ns > MAX_GAP_NS
        # Plain floats in the loop: indexing numpy arrays element by element costs more than the maths.
        ys = [float(v) for v in y]
        r1, r1d, r1dd = (np.asarray(v, dtype=float).tolist() for v in (ref.position, ref.velocity, ref.acceleration))
        u_prev = self._u_prev
        h_ns = 0 if last is None else stamp_ns - last.stamp_ns
        no_sigma = self.mode == "no_sigma"
        phi = self.nominal.phi(np.array(ys), np.asarray(r1d)).tolist() if self.nominal is not None else self._phi_prev
        cols: list[tuple[float, ...]] = []
        vs = [float(v) for v in speed] if speed is not None and self.uses_speed else None
        for k in range(self.n):
            obs = self.observers[k]
            g = self.gains[k]
            u_in = u_prev[k] + g.mu * self._phi_prev[k]  # b u + phi0 = (u + mu phi0) / mu; phi0 = 0 unmodelled
            if isinstance(obs, KalmanObserver):
                v = vs[k] if vs is not None else None
                x = obs.reset(ys[k], v) if restart else obs.propagate(h_ns, u_in, self._y_prev[k], ys[k], v)
            else:
                x = obs.reset(ys[k]) if restart else obs.propagate(h_ns, u_in, self._y_prev[k], ys[k])
            law = backstepping(x[0], x[1], 0.0 if no_sigma else x[2] + phi[k], r1[k], r1d[k], r1dd[k], g.alpha1,
                               g.alpha2, g.mu)
            cols.append((saturate(law.u, g.saturation), law.u, law.e1, law.e2, x[0], x[1], x[2]))
        if restart:
            self.restarts += 1
        self._y_prev = ys
        self._phi_prev = phi
        u, u_raw, e1, e2, eta1, eta2, sigma = (np.array(c) for c in zip(*cols, strict=True))
        self._u_prev = u.tolist()
        self._last = ControlStep(stamp_ns, u, u_raw, e1, e2, eta1, eta2, sigma, restart)
        return self._last


@dataclass(frozen=True)
class BankStep:
    """One sample of every run of an EhgoBank: (runs, joints) arrays, as in ControlStep."""

    u: Vec
    u_raw: Vec
    e1: Vec
    e2: Vec
    eta1: Vec
    eta2: Vec
    sigma: Vec


class EhgoBank:
    """EhgoController for many runs at once, at a fixed sample period (the batch sweep).

    Run i has its own gains[i] (one JointGains per joint) and mode. The maths is that of
    EhgoController, term for term on (runs, joints) arrays: the observer starts at the first
    sample (Ehgo.reset), then follows the exact discretisation of eqs. (16)-(18) over the
    period; the law is eq. (11) (backstepping) and the saturation eq. (19).
    """

    def __init__(self, gains: Sequence[Sequence[JointGains]], period_ns: int, hold: str = "zoh",
                 modes: Sequence[str] | None = None) -> None:
        modes = list(modes) if modes is not None else ["ehgo"] * len(gains)
        bad = [m for m in modes if m not in BANK_MODES]
        if bad or len(modes) != len(gains):
            raise ValueError(f"modes must be one of {BANK_MODES} per run, got {modes}")
        if len({len(g) for g in gains}) != 1:
            raise ValueError("every run needs gains for the same joints")
        discs = [[discretise(g, period_ns * 1e-9, hold) for g in run] for run in gains]
        # Axes (row, [column,] run, joint): one array operation updates every estimate of every run.
        self._ad = np.array([[d.ad for d in run] for run in discs]).transpose(2, 3, 0, 1)
        self._gu, self._gy, self._g1 = (np.array([[getattr(d, f) for d in run] for run in discs]).transpose(2, 0, 1)
                                        for f in ("gu", "gy", "g1"))
        self.alpha1, self.alpha2, self.mu, self.saturation = (
            np.array([[getattr(g, f) for g in run] for run in gains]) for f in ("alpha1", "alpha2", "mu", "saturation"))
        self._no_sigma = np.array([[m == "no_sigma"] for m in modes])
        self._x: Vec | None = None  # (eta1_hat, eta2_hat, sigma_hat) x run x joint
        self._y_prev = np.zeros(0)
        self._u_prev = np.zeros(0)

    def step(self, y: Vec, ref: Reference) -> BankStep:
        """One sample of every run: y is (runs, joints); the reference is shared."""
        if self._x is None:
            x = np.stack([y, np.zeros_like(y), np.zeros_like(y)])
        else:
            a, p, y0 = self._ad, self._x, self._y_prev
            # Term by term as Ehgo.propagate sums them, so each run matches EhgoController exactly.
            x = (a[:, 0] * p[0] + a[:, 1] * p[1] + a[:, 2] * p[2] + self._gu * self._u_prev + self._gy * y0
                 + self._g1 * (y - y0))
        self._x = x
        law = backstepping(x[0], x[1], np.where(self._no_sigma, 0.0, x[2]), ref.position, ref.velocity,
                           ref.acceleration, self.alpha1, self.alpha2, self.mu)
        u_sat = saturate_array(law.u, self.saturation)
        self._y_prev, self._u_prev = y, u_sat
        return BankStep(u_sat, law.u, law.e1, law.e2, x[0], x[1], x[2])
