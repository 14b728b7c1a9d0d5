"""Benchmark: the cores alone (controller step, sim step, reference), batch mode and sweeps, timed whole."""

from __future__ import annotations

import time
from typing import Any

from ehgo_control.control.batch import run_batch, run_sweep, sampled_circle
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.gains import DEFAULT_GAINS
from ehgo_control.control.reference import CartesianReference, CirclePath, paper_circle
from ehgo_control.control.types import Reference
from qarm_sim.twin import QArmTwin


def _timeit(fn: Any, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def _batch_job(seconds: float, sampled: bool, epsilon_scale: float = 1.0) -> float:
    """One batch run of the nominal circle, timed whole as a user pays it: the twin, the
    controller and the reference (its table, when sampled: the cache is cleared first)."""
    sampled_circle.cache_clear()
    t0 = time.perf_counter()
    gains = [g.with_values(epsilon=g.epsilon * epsilon_scale) for g in DEFAULT_GAINS]
    twin, ctl = QArmTwin(), EhgoController(gains, hold="foh")
    path: Any
    if sampled:
        path = sampled_circle(twin.config.period_ns, round(seconds * twin.config.control_rate_hz))
    else:
        path = paper_circle()
    run_batch(twin, ctl, path, seconds)
    return time.perf_counter() - t0


def _sweep_job(runs: int, seconds: float) -> float:
    """`runs` nominal circles with different epsilons stepped as one (run_sweep), timed whole."""
    sampled_circle.cache_clear()  # the sweep pays for its reference table, as one run by one does
    t0 = time.perf_counter()
    twins = [QArmTwin() for _ in range(runs)]
    gains = [[g.with_values(epsilon=g.epsilon * (1.0 + 0.1 * i)) for g in DEFAULT_GAINS] for i in range(runs)]
    cfg = twins[0].config
    run_sweep(twins, gains, sampled_circle(cfg.period_ns, round(seconds * cfg.control_rate_hz)), seconds, hold="foh")
    return time.perf_counter() - t0


def bench_cores() -> dict[str, float]:
    ctl = EhgoController(DEFAULT_GAINS, hold="foh")
    ref = Reference.hold([0.1, 0.2, 0.3, 0.0])
    k = [0]

    def step() -> None:
        k[0] += 1
        ctl.step(k[0] * 2_000_000, [0.1, 0.2, 0.3, 0.0], ref)

    twin = QArmTwin()

    def sim_step() -> None:
        twin.step()
        twin.measure()

    circle = CartesianReference(CirclePath(), [0, 0, 0])
    kk = [0]

    def reference() -> None:
        kk[0] += 1
        circle(kk[0] * 0.002)

    out = {"controller_step_us": 1e6 * _timeit(step, 20000), "sim_step_us": 1e6 * _timeit(sim_step, 5000),
           "circle_reference_us": 1e6 * _timeit(reference, 5000)}
    seconds = 4.0
    out["batch_real_time_factor"] = seconds / _batch_job(seconds, False)
    out["batch_sampled_reference_real_time_factor"] = seconds / _batch_job(seconds, True)
    # A sweep the size of --recovery's (16 EHGO runs of 4 s), timed whole: start-up included.
    # The same 16 runs (the same epsilons) one by one, each paying for everything, against the sweep.
    runs = 16
    t0 = time.perf_counter()
    for i in range(runs):
        _batch_job(seconds, True, 1.0 + 0.1 * i)
    out["sweep_one_by_one_real_time_factor"] = runs * seconds / (time.perf_counter() - t0)
    out["sweep_real_time_factor"] = runs * seconds / _sweep_job(runs, seconds)
    out["sweep_32_real_time_factor"] = 32 * seconds / _sweep_job(32, seconds)
    return out
