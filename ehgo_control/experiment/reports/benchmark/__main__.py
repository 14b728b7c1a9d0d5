"""`scripts/benchmark`: speed figures of the loop and the tools; prints a table, writes JSON.

Not a test: the machine is shared and noisy, so each figure comes with a baseline
measured in the same run, and ratios are what to compare. The parts: cores, loops (through
DDS), transport (echo, recorder), studies (reading, Monte-Carlo).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from ehgo_control.experiment.reports.benchmark.cores import bench_cores
from ehgo_control.experiment.reports.benchmark.hil import bench_hil_twin
from ehgo_control.experiment.reports.benchmark.loops import bench_loops, bench_viewing
from ehgo_control.experiment.reports.benchmark.studies import bench_monte_carlo, bench_reading
from ehgo_control.experiment.reports.benchmark.transport import bench_echo, bench_recorder
from ehgo_control.experiment.reports.benchmark_report import update_docs
from qarm_ros.transport import isolated_env


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    ap.add_argument("--quick", action="store_true", help="cores only, no process runs")
    ap.add_argument("--update-docs", action="store_true",
                    help="write docs/benchmarks/latest.json and docs/performance.md's table from it")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    isolated_env(os.environ)  # every process of the benchmark on a private domain
    res: dict[str, Any] = {"cores": bench_cores()}
    if not args.quick:
        res["monte_carlo"] = bench_monte_carlo()
        res["echo"] = bench_echo()
        res["loops"] = bench_loops(args.out)
        res["viewing"] = bench_viewing(args.out, 1e6 / res["loops"]["processes_lockstep"]["steps_per_s"])
        res["recorder"] = bench_recorder()
        res["reading"] = bench_reading(args.out / "processes_lockstep")
        res["hil"] = bench_hil_twin(args.out)
    (args.out / "benchmark.json").write_text(json.dumps(res, indent=2))
    print("| figure | value |\n|---|---|")
    for group, values in res.items():
        for key, val in values.items():
            if isinstance(val, dict):
                for k2, v2 in val.items():
                    print(f"| {group}.{key}.{k2} | {float(v2):.4g} |")
            else:
                print(f"| {group}.{key} | {val:.4g} |")
    print(f"written: {args.out / 'benchmark.json'}")
    if args.update_docs and not args.quick:
        update_docs(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
