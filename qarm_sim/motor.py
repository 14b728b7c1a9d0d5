"""PWM-mode model of the QArm's Dynamixel servos (DXL datasheets, DC-motor reading).

In PWM mode the command is a duty cycle v in [-1, 1], i.e. -12..+12 V at the motor.
A DC motor at its output shaft gives tau = n (tau_stall v - (tau_stall / omega_nl) omega)
for n motors on a joint, and a current i = n i_stall (v - omega / omega_nl).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qarm_sim.specs import JOINT_MOTOR_COUNT, JOINT_MOTORS, MotorSpec

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class MotorArray:
    """The motors of every joint, as per-joint gains of the torque-speed line."""

    torque_per_duty: Vec  # N m per unit duty (n * stall torque)
    back_emf: Vec  # N m s/rad (n * stall torque / no-load speed)
    current_per_duty: Vec  # A per unit duty (n * stall current)
    no_load_speed: Vec  # rad/s

    @classmethod
    def from_specs(
        cls, motors: Sequence[MotorSpec] = JOINT_MOTORS, counts: Sequence[int] = JOINT_MOTOR_COUNT
    ) -> MotorArray:
        n = np.asarray(counts, dtype=float)
        return cls(
            torque_per_duty=n * np.array([m.stall_torque for m in motors]),
            back_emf=n * np.array([m.back_emf for m in motors]),
            current_per_duty=n * np.array([m.stall_current for m in motors]),
            no_load_speed=np.array([m.no_load_speed for m in motors]),
        )

    @staticmethod
    def clip_duty(duty: Vec) -> tuple[Vec, NDArray[np.bool_]]:
        """Duty limited to [-1, 1] (full supply voltage), and which joints were clipped."""
        clipped = np.minimum(np.maximum(duty, -1.0), 1.0)  # np.clip, at a third of the cost
        return clipped, clipped != duty

    def drive(self, duty: Vec) -> tuple[Vec, NDArray[np.bool_], Vec]:
        """The duty the servos apply (clipped), which joints were clipped, and the torque it gives.

        The torque is the duty term only; the back-EMF term is MuJoCo's joint damping
        (see qarm_sim/twin.py). `duty` may hold several runs, one per row.
        """
        applied, clipped = self.clip_duty(duty)
        return applied, clipped, self.torque_per_duty * applied

    def torque(self, duty: Vec, omega: Vec) -> Vec:
        """Joint torque in N m for a duty already within [-1, 1] and joint speed omega."""
        return self.torque_per_duty * duty - self.back_emf * omega

    def current(self, duty: Vec, omega: Vec) -> Vec:
        """Motor current in A (summed over the motors of a joint)."""
        return self.current_per_duty * (duty - omega / self.no_load_speed)
