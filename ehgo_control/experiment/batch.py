"""Batch mode: the twin and a controller in one Python loop, no DDS.

The same cores the nodes wrap (QArmTwin, EhgoController, references), stepped in
lockstep, for parameter sweeps, tuning and tests. Result arrays are per sample k at
t_k = k T: the state measured at t_k and the command computed from it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from ehgo_control.controller import EhgoController, Reference
from ehgo_control.reference import CartesianReference, CirclePath, JointReference, SampledReference, SmoothStart
from qarm_sim.twin import QArmTwin

Vec = NDArray[np.float64]
R = TypeVar("R")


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
    """Run `duration` seconds of sim time from the twin's present state.

    Wrap `reference` in SampledReference to share its evaluation across a sweep.
    """
    steps = round(duration * twin.config.control_rate_hz)
    keys = ("y", "q", "qd", "qdd", "r", "r_dot", "u", "u_raw", "eta1", "eta2", "sigma_hat", "duty")
    rows: dict[str, list[Vec]] = {k: [] for k in keys}
    t = np.zeros(steps)
    tool = np.zeros((steps, 3))
    t0 = twin.time_ns
    q, qd = twin.q, twin.qd
    for k in range(steps):
        stamp = twin.time_ns
        y = twin.read_encoders(q)
        ref: Reference = reference((stamp - t0) * 1e-9)
        tool[k] = twin.tool_position()
        ctl = controller.step(stamp, y, ref)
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
    return BatchResult(t=t, tool=tool, **out)


@functools.lru_cache(maxsize=4)
def sampled_circle(period_ns: int, steps: int) -> SampledReference:
    """The paper's circle, blended in from home, sampled once per process for a sweep's runs."""
    return SampledReference(SmoothStart(CartesianReference(CirclePath(), [0, 0, 0]), [0, 0, 0, 0]), period_ns, steps)


def run_parallel(fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], workers: int | None = None) -> list[R]:
    """fn(*job) for every job, in `workers` processes (default: one per core), in job order.

    Batch runs are independent and CPU-bound, so a sweep scales with the cores; `fn` must
    be a module-level function (it is pickled to the workers).
    """
    workers = workers or os.cpu_count() or 1
    if workers <= 1 or len(jobs) <= 1:
        return [fn(*job) for job in jobs]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as pool:
        return list(pool.map(fn, *zip(*jobs, strict=True)))
