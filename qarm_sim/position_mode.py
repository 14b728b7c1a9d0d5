"""Emulation of the Dynamixel position mode (joint_position_cmd on Quanser's driver).

The servo's internal controller follows a velocity/acceleration-limited profile
towards the goal (profile velocity 1.5708 rad/s, acceleration 1.0472 rad/s^2, UM)
with a proportional position loop whose output is the PWM duty. The gain is the
XM540's default Position P Gain 800 (DXL: K_P = 800/128 per encoder pulse, output
in PWM units of 885 = 100 %), i.e. about 4.6 duty per rad. The firmware's exact
profile shapes are not published; this is a faithful-in-kind emulation.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import ENCODER_COUNTS, PROFILE_ACCELERATION, PROFILE_VELOCITY

Vec = NDArray[np.float64]

DEFAULT_P_GAIN = 800.0 / 128.0 * ENCODER_COUNTS / (2.0 * math.pi) / 885.0  # duty per rad


class PositionServo:
    """Profile generator plus P(D) loop for every joint; returns duty cycles."""

    def __init__(
        self,
        n: int,
        p_gain: float = DEFAULT_P_GAIN,
        d_gain: float = 0.0,
        profile_velocity: float = PROFILE_VELOCITY,
        profile_acceleration: float = PROFILE_ACCELERATION,
    ) -> None:
        self.p_gain = p_gain
        self.d_gain = d_gain
        self.vmax = profile_velocity
        self.amax = profile_acceleration
        self.goal = np.zeros(n)
        self.pos = np.zeros(n)
        self.vel = np.zeros(n)

    def reset(self, q: Vec) -> None:
        """Hold the present position (as on torque-enable)."""
        self.goal = q.copy()
        self.pos = q.copy()
        self.vel = np.zeros_like(q)

    def set_goal(self, goal: Vec) -> None:
        self.goal = goal.copy()

    def _advance(self, dt: float) -> None:
        err = self.goal - self.pos
        # The fastest speed from which the goal can still be reached braking at amax, in steps of dt.
        ad = self.amax * dt
        reach = ad * (np.sqrt(0.25 + 2.0 * np.abs(err) / (ad * dt)) - 0.5)
        target_v = np.sign(err) * np.minimum(self.vmax, reach)
        dv = np.clip(target_v - self.vel, -self.amax * dt, self.amax * dt)
        new_vel = self.vel + dv
        step = new_vel * dt  # the same discrete kinematics the braking distance assumes
        overshoot = np.abs(step) >= np.abs(err)
        self.pos = np.where(overshoot, self.goal, self.pos + step)
        self.vel = np.where(overshoot, 0.0, new_vel)

    def duty(self, q: Vec, qd: Vec, dt: float) -> Vec:
        """Advance the profile by dt and return the duty that tracks it."""
        self._advance(dt)
        return self.p_gain * (self.pos - q) + self.d_gain * (self.vel - qd)
