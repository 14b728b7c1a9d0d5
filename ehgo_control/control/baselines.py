"""The PID baseline to compare the EHGO with, behind the same `step()` interface (the oracle,
computed torque, is control.computed_torque).

PidController: per-joint PID in PWM mode on measured angles only, with the reference
feed-forward mu r1_ddot the backstepping law also gets, a filtered derivative and
anti-windup; optionally as informed as an observer variant (the speed reading, the nominal model).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ehgo_control.control.backstepping import saturate
from ehgo_control.control.gains import GainError
from ehgo_control.control.nominal import NominalModel
from ehgo_control.control.types import Angles, ControlStep, Reference
from qarm_ros.interface import ARM_JOINTS

PID_NAMES = ("pid_kp", "pid_ki", "pid_kd", "pid_filter_rad_s")


@dataclass(frozen=True)
class PidGains:
    """u = mu (r_ddot + kd (r_dot - v_hat) + kp (r - y) + ki int(r - y)), saturated at S.

    v_hat: backward difference of y through a first-order filter at filter_rad_s.
    """

    kp: float
    ki: float
    kd: float
    filter_rad_s: float
    mu: float
    saturation: float

    def validated(self, joint: str) -> PidGains:
        for name in ("kp", "ki", "kd", "filter_rad_s", "mu", "saturation"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or math.isnan(v) or v < 0 or (v == 0 and name in (
                    "filter_rad_s", "mu", "saturation")):
                raise GainError(f"{joint}.pid.{name} must be > 0 (kp, ki, kd >= 0), got {v}")
        if self.ki > 0 and not self.kd * self.kp > self.ki:
            raise GainError(f"{joint}.pid.ki: s^3 + kd s^2 + kp s + ki is not Hurwitz (needs kd*kp > ki)")
        return self

    @classmethod
    def for_bandwidth(cls, omega: float, filter_rad_s: float, mu: float, saturation: float) -> PidGains:
        """Error poles at (s + omega)^2 (s + omega/3): the EHGO's outer-loop bandwidth for alpha = omega."""
        w, w3 = omega, omega / 3.0
        return cls(kp=w * w + 2 * w * w3, ki=w * w * w3, kd=2 * w + w3, filter_rad_s=filter_rad_s, mu=mu,
                   saturation=saturation)


# The PID baseline at the EHGO's outer-loop bandwidth (alpha = 30, derivative filter 150 rad/s).
DEFAULT_PID = PidGains.for_bandwidth(30.0, 150.0, 1.0, 1.0)


def default_pid_values(joints: Sequence[str] = ARM_JOINTS) -> dict[str, float]:
    """The flat `<joint>.pid_*` defaults; mu and saturation are shared with the EHGO's gains."""
    return {f"{j}.{name}": float(getattr(DEFAULT_PID, name[4:])) for j in joints for name in PID_NAMES}


def pid_gains_from(values: Mapping[str, Any], joints: Sequence[str] = ARM_JOINTS) -> list[PidGains]:
    """PID gains per joint from flat values; mu and saturation are the EHGO's `<joint>.mu`, `.saturation`."""
    out = []
    for joint in joints:
        try:
            kp, ki, kd, filt = (float(values[f"{joint}.{n}"]) for n in PID_NAMES)
            g = PidGains(kp, ki, kd, filt, mu=float(values[f"{joint}.mu"]),
                         saturation=float(values[f"{joint}.saturation"]))
        except (TypeError, ValueError) as exc:
            raise GainError(f"{joint}: PID gains must be numbers ({exc})") from None
        out.append(g.validated(joint))
    return out


class PidController:
    """Decentralised PID with feed-forward; anti-windup by conditional integration.

    `use_speed`: the derivative term takes the servos' speed reading (through the same first-order
    filter) in place of the angles' backward difference, the PID equally informed as an observer
    that fuses the reading (control.kalman). A sample without a reading (NaN) falls back to the
    difference for that joint.

    `nominal`: the nominal model of the model-assisted EHGO (control.nominal) as feed-forward, the PID
    as informed as that variant: u = mu (r_ddot + PID - phi0(y)), with the model's mu.
    """

    def __init__(self, gains: Sequence[PidGains], use_speed: bool = False, nominal: NominalModel | None = None
                 ) -> None:
        if nominal is not None:
            if len(nominal.b) != len(gains):
                raise ValueError(f"the nominal model has {len(nominal.b)} joints, the PID gains {len(gains)}")
            gains = [replace(g, mu=float(m)) for g, m in zip(gains, nominal.mu, strict=True)]
        self.nominal = nominal
        self.gains = list(gains)
        self.uses_speed = use_speed
        n = len(self.gains)
        self.n = n
        self._last: ControlStep | None = None
        self._y = np.zeros(n)
        self._v = np.zeros(n)
        self._i = np.zeros(n)

    def update_gains(self, values: Mapping[str, Any], names: Sequence[str]) -> None:
        """Apply the flat values of the joints that `names` touch (GainError if any PID gain is bad)."""
        new = pid_gains_from(values)
        for k, joint in enumerate(ARM_JOINTS[: self.n]):
            if any(n.startswith(f"{joint}.") for n in names):
                self.gains[k] = new[k] if self.nominal is None else replace(new[k], mu=float(self.nominal.mu[k]))

    def step(self, stamp_ns: int, y: Angles, ref: Reference, speed: Angles | None = None) -> ControlStep:
        last = self._last
        if last is not None and stamp_ns == last.stamp_ns:
            return last
        yv = np.asarray(y, dtype=float)
        restart = last is None or stamp_ns < last.stamp_ns
        if restart:
            self._v[:] = 0.0
            self._i[:] = 0.0
        else:
            assert last is not None
            h = (stamp_ns - last.stamp_ns) * 1e-9
            a = np.exp(-np.array([g.filter_rad_s for g in self.gains]) * h)
            rate = (yv - self._y) / h
            if self.uses_speed and speed is not None:
                read = np.asarray(speed, dtype=float)[: self.n]
                rate = np.where(np.isfinite(read), read, rate)
            self._v = a * self._v + (1.0 - a) * rate
        self._y = yv.copy()
        u, u_raw = np.empty(self.n), np.empty(self.n)
        e1 = yv - ref.position
        e2 = self._v - ref.velocity
        phi = self.nominal.phi(yv, ref.velocity) if self.nominal is not None else np.zeros(self.n)
        for k, g in enumerate(self.gains):
            acc = ref.acceleration[k] - g.kd * e2[k] - g.kp * e1[k] + g.ki * self._i[k] - phi[k]
            u_raw[k] = g.mu * acc
            u[k] = saturate(u_raw[k], g.saturation)
            if not restart and (u[k] == u_raw[k] or np.sign(e1[k]) == np.sign(u_raw[k])):
                self._i[k] -= e1[k] * (stamp_ns - last.stamp_ns) * 1e-9  # type: ignore[union-attr]
        sigma_equiv = -np.array([g.ki for g in self.gains]) * self._i
        self._last = ControlStep(stamp_ns, u, u_raw, e1, e2, yv.copy(), self._v.copy(), sigma_equiv, restart)
        return self._last
