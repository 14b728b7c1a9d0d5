"""Batch mode: the twin and a controller in one Python loop, no DDS.

The same cores the nodes wrap (QArmTwin, EhgoController, references), stepped in
lockstep, for parameter sweeps, tuning and tests: run_batch runs one, run_sweep many at
once. Result arrays are per sample k at t_k = k T: the state measured at t_k and the
command computed from it.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from ehgo_control.control.controller import EhgoBank
from ehgo_control.control.gains import JointGains
from ehgo_control.control.reference import JointReference, SampledReference, paper_circle
from ehgo_control.control.types import Controller, ControlStep, Reference, SpeedController
from qarm_sim.kinematics import tool_points
from qarm_sim.twin import QArmTwin
from qarm_sim.twin_bank import TwinBank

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
    twin: QArmTwin, controller: Controller | None, reference: JointReference, duration: float,
) -> BatchResult:
    """Run `duration` seconds of sim time from the twin's present state.

    `controller` is any object with the `Controller` protocol's step(); None runs the
    twin's position mode, its servos' goal the reference (u is then 0, the estimates NaN).
    Wrap `reference` in SampledReference to share its evaluation across a sweep.
    """
    if controller is None and not twin.any_position:
        raise ValueError("run_batch without a controller needs a twin in position mode")
    steps = round(duration * twin.config.control_rate_hz)
    keys = ("y", "q", "qd", "qdd", "r", "r_dot", "u", "u_raw", "eta1", "eta2", "sigma_hat", "duty")
    rows: dict[str, list[Vec]] = {k: [] for k in keys}
    t = np.zeros(steps)
    t0 = twin.time_ns
    q, qd = twin.q, twin.qd
    for k in range(steps):
        stamp = twin.time_ns
        y = twin.read_encoders(q)
        ref: Reference = reference((stamp - t0) * 1e-9)
        if controller is None:
            twin.set_position_goal(ref.position)
            ctl = _servo_step(stamp, len(y))
        else:
            if getattr(controller, "uses_speed", False):  # a controller that takes the servos' speed reading
                ctl = cast(SpeedController, controller).step(stamp, cast("Sequence[float]", y), ref,
                                                             speed=twin.speed_reading())
            else:
                ctl = controller.step(stamp, cast("Sequence[float]", y), ref)
            twin.set_u(ctl.u)
        truth = twin.step()
        t[k] = (stamp - t0) * 1e-9
        for key, val in (
            ("y", y), ("q", q), ("qd", qd), ("qdd", truth.acceleration),
            ("r", ref.position), ("r_dot", ref.velocity), ("u", ctl.u), ("u_raw", ctl.u_raw),
            ("eta1", ctl.eta1), ("eta2", ctl.eta2), ("sigma_hat", ctl.sigma), ("duty", truth.duty),
        ):
            rows[key].append(val)
        q, qd = truth.position, truth.velocity
    n = twin.q.shape[0]
    out = {k: np.array(v, dtype=float).reshape(steps, n) for k, v in rows.items()}
    return BatchResult(t=t, tool=tool_points(out["q"]), **out)  # QArmTwin.tool_position of each state, at once


def _servo_step(stamp_ns: int, n: int) -> ControlStep:
    zero, nan = np.zeros(n), np.full(n, np.nan)
    return ControlStep(stamp_ns, zero, zero, nan, nan, nan, nan, nan, False)


@functools.lru_cache(maxsize=4)
def sampled_circle(period_ns: int, steps: int) -> SampledReference:
    """The paper's circle, blended in from home, sampled once per process for a sweep's runs."""
    return SampledReference(paper_circle(), period_ns, steps)


def run_sweep(
    twins: Sequence[QArmTwin], gains: Sequence[Sequence[JointGains]], reference: JointReference, duration: float,
    hold: str = "zoh", modes: Sequence[str] | None = None,
) -> list[BatchResult]:
    """run_batch for many runs at once: run i is twins[i] under EhgoController(gains[i], hold, modes[i]).

    The runs share the reference and the start time, and are stepped as one (TwinBank and
    EhgoBank): the array maths is done once per step for every run, so a sweep of N runs
    costs little more than N MuJoCo steps per period. Each result equals, bit for bit, that
    of run_batch on the same run.
    """
    n_runs = len(twins)
    modes = list(modes) if modes is not None else ["ehgo"] * n_runs
    if not n_runs or not (len(gains) == len(modes) == n_runs):
        raise ValueError(f"run_sweep needs one gains list and one mode per twin ({n_runs})")
    period_ns = twins[0].config.period_ns
    steps = round(duration * twins[0].config.control_rate_hz)
    controller = EhgoBank(gains, period_ns, hold, modes)
    n = twins[0].q.shape[0]
    keys = ("y", "q", "qd", "qdd", "u", "u_raw", "eta1", "eta2", "sigma_hat", "duty")
    rows = {k: np.zeros((steps, n_runs, n)) for k in keys}
    r, r_dot = np.zeros((steps, n)), np.zeros((steps, n))
    with TwinBank(twins) as bank:
        t0 = bank.time_ns
        t: Vec = np.asarray((np.arange(steps) * period_ns) * 1e-9, dtype=np.float64)
        q, qd = bank.q(), bank.qd()
        for k in range(steps):
            y = bank.read_encoders(q)
            ref: Reference = reference((bank.time_ns - t0) * 1e-9)
            ctl = controller.step(y, ref)
            q1, qd1, qdd, duty = bank.step(ctl.u)
            for key, val in (("y", y), ("q", q), ("qd", qd), ("qdd", qdd), ("u", ctl.u), ("u_raw", ctl.u_raw),
                             ("eta1", ctl.eta1), ("eta2", ctl.eta2), ("sigma_hat", ctl.sigma), ("duty", duty)):
                rows[key][k] = val
            r[k], r_dot[k] = ref.position, ref.velocity
            q, qd = q1, qd1
    q_all = rows["q"]
    tool = tool_points(q_all.reshape(-1, q_all.shape[-1])).reshape(steps, n_runs, 3)  # TwinBank.tool_positions
    return [BatchResult(t=t, r=r, r_dot=r_dot, tool=tool[:, i], **{k: v[:, i] for k, v in rows.items()})
            for i in range(n_runs)]
