"""The oracle baseline: computed torque on the twin's exact MuJoCo model, behind the same `step()` interface.

Exact model, true state, known disturbance; it imposes qdd = v with v the state-feedback law of
eq. (12): this *is* eq. (11) with the true state and the true sigma, so it is also Theorem 1's
state-feedback reference e_kd.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from ehgo_control.control.backstepping import backstepping, saturate
from ehgo_control.control.gains import GainSet, JointGains, changed_joints
from ehgo_control.control.observer import sigma_of
from ehgo_control.control.types import Angles, ControlStep, Reference
from qarm_sim.disturbance import Disturbance
from qarm_sim.twin import QArmTwin


class ComputedTorque:
    """Oracle: u such that qdd = v exactly on the twin's own model, from the true state.

    v_k = -alpha2 e2 - e1 + r2_dot with e1, e2 on the true q, qd (eq. 12). Coulomb friction
    is compensated with a smooth sign (tanh, 0.01 rad/s), the disturbance as known.
    """

    def __init__(self, twin: QArmTwin, gains: Sequence[JointGains], xi: Sequence[float],
                 disturbance: Disturbance | None = None) -> None:
        self.twin = twin
        self.model = twin.model
        self.data = mujoco.MjData(twin.model)
        self.gains = GainSet(gains)
        self.xi = np.asarray(xi, dtype=float)
        self.disturbance = disturbance
        self.dofs = twin.dofs
        self.coulomb = self.model.dof_frictionloss[self.dofs].copy()
        self.damping = self.model.dof_damping[self.dofs].copy()
        self._last: ControlStep | None = None

    def update_gains(self, values: Mapping[str, Any], names: Sequence[str]) -> None:
        """The law's alpha1, alpha2 and S of the joints that `names` touch (GainError if bad)."""
        for k, g in changed_joints(values, names).items():
            self.gains = self.gains.replaced(k, g)

    def step(self, stamp_ns: int, y: Angles, ref: Reference) -> ControlStep:
        last = self._last
        if last is not None and stamp_ns == last.stamp_ns:
            return last
        q, qd = self.twin.q, self.twin.qd
        n = len(self.gains)
        v, e1, e2 = np.empty(n), np.empty(n), np.empty(n)
        for k, g in enumerate(self.gains):
            law = backstepping(q[k], qd[k], 0.0, ref.position[k], ref.velocity[k], ref.acceleration[k],
                               g.alpha1, g.alpha2, 1.0)
            v[k], e1[k], e2[k] = law.u, law.e1, law.e2  # with mu = 1 and sigma = 0, Gamma = v
        d = self.data
        d.qpos[self.dofs], d.qvel[self.dofs] = q, qd
        mujoco.mj_forward(self.model, d)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, d, full)  # includes the armature, which mj_rne leaves out
        inertia = full[np.ix_(self.dofs, self.dofs)]
        torque = inertia @ v + d.qfrc_bias[self.dofs] + self.damping * qd + self.coulomb * np.tanh(qd / 0.01)
        u_raw = torque / (self.twin.motors.torque_per_duty * self.xi)
        if self.disturbance is not None:
            u_raw = u_raw - self.disturbance(stamp_ns * 1e-9)
        u = np.array([saturate(x, g.saturation) for x, g in zip(u_raw, self.gains, strict=True)])
        sigma = sigma_of(v, u, self.gains.mu)  # what it implies for eq. 3
        self._last = ControlStep(stamp_ns, u, u_raw, e1, e2, q.copy(), qd.copy(), sigma, last is None)
        return self._last
