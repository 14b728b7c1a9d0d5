"""N QArm twins stepped together, for batch sweeps (no ROS).

Each run keeps its own QArmTwin (its own MjModel and MjData, so mass, payload, encoder
and disturbance may differ per run); what the bank shares is the array maths around
MuJoCo, done once for all runs on (runs, joints) arrays. Per run, the numbers are those of
QArmTwin.step and QArmTwin.read_encoders, operation for operation, so a sweep gives the
same results as its runs one by one (test_sweep checks it bit for bit).

Only PWM mode with torque on is banked: position mode and the watchdog belong to the
sim node's single twin.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from qarm_sim import kinematics
from qarm_sim.readings import NS_PER_S
from qarm_sim.sensors import quantise
from qarm_sim.twin import QArmTwin

Arr = NDArray[np.float64]


class TwinBank:
    """Twins that share a control rate, a start time and PWM mode, stepped as one."""

    def __init__(self, twins: Sequence[QArmTwin]) -> None:
        if not twins:
            raise ValueError("a TwinBank needs at least one twin")
        first = twins[0].config
        for i, tw in enumerate(twins):
            cfg = tw.config
            if (cfg.period_ns, cfg.substeps) != (first.period_ns, first.substeps):
                raise ValueError(f"twin {i}: control and physics rates must match those of twin 0")
            if tw.time_ns != twins[0].time_ns:
                raise ValueError(f"twin {i}: every twin must start at the same time")
            if tw.any_position:
                raise ValueError(f"twin {i}: position mode is not banked; run it with run_batch")
        self.twins = list(twins)
        self.n_runs = len(self.twins)
        self.xi = np.stack([tw.xi for tw in self.twins])
        self.motors = self.twins[0].motors
        if any(not np.array_equal(tw.motors.torque_per_duty, self.motors.torque_per_duty) for tw in self.twins):
            raise ValueError("every twin must have the same motors")
        dist = [tw.config.disturbance for tw in self.twins]
        self._amp, self._omega, self._phase = (np.stack(c) for c in zip(*(d.coefficients() for d in dist), strict=True))
        self._disturbed = any(d.active for d in dist)
        self._resolution = np.array([tw.encoder.resolution for tw in self.twins])[:, None]
        self._noisy = [i for i, tw in enumerate(self.twins) if tw.encoder.noise_std > 0.0]
        self._delayed = [i for i, tw in enumerate(self.twins) if tw.config.command_delay_steps]
        self._period = self.twins[0].period_s
        self._substeps = first.substeps
        # Views into each MjData, taken once (MuJoCo never moves these buffers).
        self._qpos = [tw.data.qpos for tw in self.twins]
        self._qvel = [tw.data.qvel for tw in self.twins]
        self._physics = [(tw.model, tw.data, tw.data.ctrl) for tw in self.twins]
        self._dofs = self.twins[0].dofs
        if any(not np.array_equal(tw.dofs, self._dofs) for tw in self.twins):
            raise ValueError("every twin must have the same joints")
        self._steps = 0
        self._qd = self.qd()
        self._duty = np.zeros_like(self.xi)

    def close(self) -> None:
        """Hand the time and the last duty back to each twin, so that it can go on alone."""
        if self._steps:
            for i, tw in enumerate(self.twins):
                tw.end_period(self._duty[i], self._steps)
            self._steps = 0

    def __enter__(self) -> TwinBank:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @property
    def time_ns(self) -> int:
        return self.twins[0].time_ns + self._steps * self.twins[0].config.period_ns

    def q(self) -> Arr:
        return np.array(self._qpos)[:, self._dofs]

    def qd(self) -> Arr:
        return np.array(self._qvel)[:, self._dofs]

    def tool_positions(self) -> Arr:
        """QArmTwin.tool_position of every run: FK of the angles now, (runs, 3)."""
        return kinematics.tool_points(self.q())

    def read_encoders(self, q: Arr) -> Arr:
        """QArmTwin.read_encoders for every run: q is (runs, joints); each noisy twin draws from its own
        encoder's generator, in the order it would alone, and one quantisation reads them all."""
        if self._noisy:
            q = q.copy()
            for i in self._noisy:
                q[i] += self.twins[i].encoder.noise(q[i].shape)
        return quantise(q, self._resolution)

    def step(self, u: Arr) -> tuple[Arr, Arr, Arr, Arr]:
        """QArmTwin.set_u(u[i]) then .step() for every run i, as one.

        Returns (q, qd, mean acceleration over the period, applied duty), each (runs, joints).
        """
        if self._delayed:
            u = u.copy()
            for i in self._delayed:
                u[i] = self.twins[i].delay_command(u[i])
        qd0 = self._qd
        duty = self.xi * u
        if self._disturbed:
            delta = self._amp * np.sin(self._omega * (self.time_ns / NS_PER_S) + self._phase)
            duty = duty + self.xi * delta
        duty, _clipped, torque = self.motors.drive(duty)
        substeps = self._substeps
        for (model, data, ctrl), tq in zip(self._physics, torque, strict=True):
            ctrl[:] = tq
            mujoco.mj_step(model, data, substeps)
        self._steps += 1
        self._duty = duty
        q1, qd1 = self.q(), self.qd()
        self._qd = qd1
        return q1, qd1, (qd1 - qd0) / self._period, duty
