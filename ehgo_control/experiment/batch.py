"""Batch mode: the twin and a controller in one Python loop, no DDS.

The same cores the nodes wrap (QArmTwin, EhgoController, references), stepped in
lockstep, for parameter sweeps, tuning and tests. Result arrays are per sample k at
t_k = k T: the state measured at t_k and the command computed from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ehgo_control.controller import EhgoController, Reference
from ehgo_control.reference import JointReference
from qarm_sim.twin import QArmTwin

Vec = NDArray[np.float64]


@dataclass
class BatchResult:
    t: Vec
    y: Vec  # measured angles
    q: Vec  # true angles
    qd: Vec  # true velocities
    qdd: Vec  # mean true acceleration over [t_k, t_k+1]
    r: Vec
    r_dot: Vec
    u: Vec
    u_raw: Vec
    eta1: Vec
    eta2: Vec
    sigma_hat: Vec
    duty: Vec
    tool: Vec
    tool_ref: Vec | None = None


def run_batch(
    twin: QArmTwin, controller: EhgoController, reference: JointReference, duration: float,
) -> BatchResult:
    """Run `duration` seconds of sim time from the twin's present state."""
    steps = round(duration * twin.config.control_rate_hz)
    n = twin.q.shape[0]
    keys = ("y", "q", "qd", "qdd", "r", "r_dot", "u", "u_raw", "eta1", "eta2", "sigma_hat", "duty")
    out = {k: np.zeros((steps, n)) for k in keys}
    t = np.zeros(steps)
    tool = np.zeros((steps, 3))
    t0 = twin.time_ns
    for k in range(steps):
        reading = twin.measure()
        stamp = twin.time_ns
        ref: Reference = reference((stamp - t0) * 1e-9)
        q, qd = twin.q, twin.qd
        tool[k] = twin.tool_position()
        ctl = controller.step(stamp, reading.position, ref)
        twin.set_u(ctl.u)
        truth = twin.step()
        t[k] = (stamp - t0) * 1e-9
        for key, val in (
            ("y", reading.position), ("q", q), ("qd", qd), ("qdd", truth.acceleration),
            ("r", ref.position), ("r_dot", ref.velocity), ("u", ctl.u), ("u_raw", ctl.u_raw),
            ("eta1", ctl.eta1), ("eta2", ctl.eta2), ("sigma_hat", ctl.sigma), ("duty", truth.duty),
        ):
            out[key][k] = val
    return BatchResult(t=t, tool=tool, **out)
