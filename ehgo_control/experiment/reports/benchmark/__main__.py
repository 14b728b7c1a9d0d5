"""`scripts/benchmark`: speed figures of the loop and the tools; prints a table, writes JSON.

Not a test: the machine is shared and noisy, so each figure comes with a baseline
measured in the same run, and ratios are what to compare. The parts: cores, loops (through
DDS), transport (echo, recorder), studies (reading, Monte-Carlo), the HIL twin, viewing.
The default takes a few minutes (Monte-Carlo on fewer twins, once; the HIL twin for 4 s; no
video); `--full` measures everything at full size, and is what `--update-docs` records.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ehgo_control.experiment.reports.benchmark import soak, step_cost
from ehgo_control.experiment.reports.benchmark.cores import bench_cores
from ehgo_control.experiment.reports.benchmark.hil import bench_hil_twin
from ehgo_control.experiment.reports.benchmark.loops import bench_loops, bench_viewing
from ehgo_control.experiment.reports.benchmark.studies import bench_monte_carlo, bench_reading
from ehgo_control.experiment.reports.benchmark.targets import bench_user_run, suite_time, targets
from ehgo_control.experiment.reports.benchmark.targets import table as targets_table
from ehgo_control.experiment.reports.benchmark.transport import bench_delivery, bench_echo, bench_recorder
from ehgo_control.experiment.reports.benchmark_report import update_docs
from ehgo_control.experiment.run.runner import GRAPH_FILE
from qarm_ros.transport import isolated_env


def timed(name: str, work: Callable[[], Any], times: dict[str, float]) -> Any:
    """Run one part, saying so (and how long it took) on stderr."""
    sys.stderr.write(f"[benchmark] {name} ...\n")
    t0 = time.perf_counter()
    out = work()
    times[name] = time.perf_counter() - t0
    sys.stderr.write(f"[benchmark] {name}: {times[name]:.0f} s\n")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    ap.add_argument("--quick", action="store_true", help="cores only, no process runs")
    ap.add_argument("--full", action="store_true",
                    help="everything at full size (Monte-Carlo 64 twins x 3, viewing, the HIL twin for 8 s)")
    ap.add_argument("--soak", type=float, default=None, metavar="MINUTES",
                    help="only the soak: a wall-clock run of MINUTES with the recorder and foxglove_live; memory "
                         "of every process and late commands over time (docs/performance.md's soak figures)")
    ap.add_argument("--update-docs", action="store_true",
                    help="write docs/performance.md's tables: the targets (docs/benchmarks/targets.json), with "
                         "--full the figures too (latest.json); with --soak the soak's figures and table")
    args = ap.parse_args(argv)
    if args.update_docs and args.quick:
        ap.error("--update-docs needs the process runs: drop --quick")
    args.out.mkdir(parents=True, exist_ok=True)

    isolated_env(os.environ)  # every process of the benchmark on a private domain
    if args.soak is not None:
        return soak_main(args.out, args.soak, args.update_docs)
    times: dict[str, float] = {}
    res: dict[str, Any] = {"cores": timed("cores", bench_cores, times)}
    if not args.quick:
        mc = {"twins": 64, "repeats": 3} if args.full else {"twins": 16, "repeats": 1}
        res["monte_carlo"] = timed("monte_carlo", lambda: bench_monte_carlo(**mc), times)
        res["echo"] = timed("echo", bench_echo, times)
        res["delivery"] = timed("delivery", bench_delivery, times)
        res["loops"] = timed("loops", lambda: bench_loops(args.out), times)
        res["step"] = lockstep_split(res, args.out / "processes_lockstep")
        if args.full:
            step_us = 1e6 / res["loops"]["processes_lockstep"]["steps_per_s"]
            res["viewing"] = timed("viewing", lambda: bench_viewing(args.out, step_us), times)
        res["recorder"] = timed("recorder", bench_recorder, times)
        res["reading"] = timed("reading", lambda: bench_reading(args.out / "processes_lockstep"), times)
        res["hil"] = timed("hil", lambda: bench_hil_twin(args.out, 8.0 if args.full else 4.0), times)
        res["user_run"] = timed("user_run", lambda: bench_user_run(args.out), times)
    res["wall_s"] = times
    res["full"] = float(args.full)
    print("| figure | value |\n|---|---|")
    for group, values in res.items():
        if not isinstance(values, dict):
            continue
        for key, val in values.items():
            if isinstance(val, dict):
                for k2, v2 in val.items():
                    print(f"| {group}.{key}.{k2} | {float(v2):.4g} |")
            elif isinstance(val, int | float):
                print(f"| {group}.{key} | {val:.4g} |")
    if not args.quick:
        res["targets"] = targets(res, suite_time())
        print(f"\nWhere the user waits (issue 28's targets):\n{targets_table(res['targets'])}")
        floor = res["echo"]["round_trips_per_s"]
        print(f"\nThe lockstep step (processes), split:\n{step_cost.table(res['step'], floor)}")
    (args.out / "benchmark.json").write_text(json.dumps(res, indent=2))
    print(f"written: {args.out / 'benchmark.json'}")
    if args.update_docs:
        update_docs(res)
    return 0


def lockstep_split(res: dict[str, Any], folder: Path) -> dict[str, Any]:
    """step_cost.split of the processes_lockstep run (its graph.json, its CPU) with this benchmark's costs."""
    run = res["loops"]["processes_lockstep"]
    graph = json.loads((folder / GRAPH_FILE).read_text())["subscriptions"]
    cpu = {k.removeprefix("cpu_"): v for k, v in run.items() if k.startswith("cpu_")}
    return step_cost.split(graph, res["delivery"], cpu, run["steps_per_s"], res["cores"]["controller_step_us"],
                           res["cores"]["sim_step_us"], os.cpu_count() or 1)


def soak_main(out: Path, minutes: float, update_docs: bool) -> int:
    res = soak.soak(out, minutes)
    path = soak.write(res, out)
    text = soak.table(res)
    print(text)
    print(f"written: {path}, {res['figure']}")
    if update_docs:
        soak.update_docs(res, text)
    return 0  # a soak measures; an incomplete recording (a busy machine's niced recorder) is in its table


if __name__ == "__main__":
    sys.exit(main())
