"""Benchmark: where the user waits (issue 28's targets), each a ratio against a baseline of the same run.

- `run_experiment` from the command to its exit, against its own stepping time (the bag's receive
  times of the first and the last state), split into start-up, stepping and the rest (stop,
  analysis, figures); USER_RUNS runs, each ratio their median;
- `analyze_run` of that run (its own process, figures drawn), against the same stepping time;
- lockstep with processes and composed, against the bare echo floor of the same benchmark;
- Monte-Carlo per twin-step (one process) against run_sweep's (the cores part);
- the benchmark's own wall time, and the last whole suite's (`runs/suite_time.json`, written by
  the test plugin at the end of a whole `./scripts/test`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from statistics import median
from typing import Any

from mcap.reader import make_reader

from ehgo_control.recording.mcap_files import bag_files
from ehgo_control.recording.recorder_node import header_stamp
from qarm_ros.provenance import checkout

SUITE_TIME = "suite_time.json"  # under runs/: the last whole suite's wall time (test/conftest.py)
TARGETS = {  # name: (target, "max" or "min")
    "run_experiment_wall_over_stepping": (1.3, "max"),
    "analyze_run_over_stepping": (0.15, "max"),
    "processes_lockstep_over_echo_floor": (0.40, "min"),
    "composed_lockstep_over_echo_floor": (0.50, "min"),
    "monte_carlo_over_sweep_per_twin_step": (1.5, "max"),
    "benchmark_default_min": (5.0, "max"),
    "suite_min": (10.0, "max"),
}


def checkout_root() -> Path | None:
    """The source checkout: the package's own, $QARM_EHGO_REPO or the working directory."""
    for root in (checkout(), os.environ.get("QARM_EHGO_REPO"), Path.cwd()):
        if root and (Path(root) / "package.xml").is_file() and (Path(root) / "scripts").is_dir():
            return Path(root)
    return None


def _command(script: str, module: str) -> list[str]:
    """The user's command (scripts/<script>) where the checkout is at hand, else its module."""
    root = checkout_root()
    return [str(root / "scripts" / script)] if root is not None else [sys.executable, "-m", module]


def _state_span(folder: Path) -> tuple[float, float]:
    """Wall times (s, epoch) the recorder received the first stepped state (stamp > 0) and the last."""
    files = bag_files(folder)
    first = last = None
    for file in files:
        with open(file, "rb") as f:  # one pass: the receive time and the header stamp of each state
            stepped = [m.log_time for _s, _c, m in make_reader(f).iter_messages(topics=["/qarm/joint_states"])
                       if header_stamp(m.data) > 0]
        if stepped:
            first = stepped[0] if first is None else first
            last = stepped[-1]
    if first is None or last is None:
        raise RuntimeError(f"{folder}: no stepped state recorded")
    return first * 1e-9, last * 1e-9


USER_RUNS = 3  # run_experiment (and analyze_run of it) this many times: a single run's ratios spread by 5-10 %


def _user_run(folder: Path) -> dict[str, float]:
    """`run_experiment` (the default run) into `folder` and `analyze_run` of it, each timed as its own command."""
    t0 = time.time()
    subprocess.run([*_command("run_experiment", "ehgo_control.experiment.cli"), "--out", str(folder),
                    "--no-progress"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.time() - t0
    first, last = _state_span(folder)
    t1 = time.perf_counter()
    subprocess.run([*_command("analyze_run", "ehgo_control.analysis.analyze"), str(folder)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    analyze = time.perf_counter() - t1
    return {"run_wall_s": wall, "start_up_s": first - t0, "stepping_s": last - first,
            "after_stepping_s": t0 + wall - last, "analyze_run_s": analyze}


def bench_user_run(out: Path, runs: int = USER_RUNS) -> dict[str, Any]:
    """`_user_run` `runs` times, one after another: the run of the median run_experiment ratio (its split),
    every run (`runs`), and the median of each target's ratio over them (`run_over_stepping`,
    `analyze_over_stepping`)."""
    each = [_user_run((out / f"user_run_{i}").resolve()) for i in range(runs)]
    run_ratio = [r["run_wall_s"] / r["stepping_s"] for r in each]
    analyze_ratio = [r["analyze_run_s"] / r["stepping_s"] for r in each]
    middle = sorted(range(runs), key=lambda i: run_ratio[i])[runs // 2]
    return {**each[middle], "runs": each, "run_over_stepping": float(median(run_ratio)),
            "analyze_over_stepping": float(median(analyze_ratio))}


def suite_time() -> dict[str, Any] | None:
    """The last whole suite's record (wall s, workers, outcome, commit, when), if one was written."""
    root = checkout_root()
    if root is None:
        return None
    path = root / "runs" / SUITE_TIME
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return None


def targets(res: dict[str, Any], suite: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Each target's ratio (or minutes) and whether it is met; a part not measured is left out."""
    got: dict[str, float] = {}
    if (ur := res.get("user_run")) is not None:
        got["run_experiment_wall_over_stepping"] = ur.get("run_over_stepping", ur["run_wall_s"] / ur["stepping_s"])
        got["analyze_run_over_stepping"] = ur.get("analyze_over_stepping", ur["analyze_run_s"] / ur["stepping_s"])
    if "loops" in res and "echo" in res:
        floor = res["echo"]["round_trips_per_s"]
        got["processes_lockstep_over_echo_floor"] = res["loops"]["processes_lockstep"]["steps_per_s"] / floor
        got["composed_lockstep_over_echo_floor"] = res["loops"]["composed_lockstep"]["steps_per_s"] / floor
    if "monte_carlo" in res:
        got["monte_carlo_over_sweep_per_twin_step"] = (res["cores"]["sweep_real_time_factor"]
                                                       / res["monte_carlo"]["in_process_twin_s_per_s"])
    if "wall_s" in res and not res.get("full"):
        got["benchmark_default_min"] = sum(res["wall_s"].values()) / 60.0
    if suite is not None and "wall_s" in suite:
        got["suite_min"] = float(suite["wall_s"]) / 60.0
    notes = {}
    if suite is not None:
        loaded = ", a CPU-bound process beside it" if suite.get("loaded") else ""
        notes["suite_min"] = (f"{suite.get('collected', '?')} tests, {suite.get('failed', '?')} failed, "
                              f"{suite.get('workers', '?')} workers{loaded}, "
                              f"commit {str(suite.get('commit', '?'))[:12]}, {suite.get('date', '?')}")
    out = {}
    for name, value in got.items():
        target, kind = TARGETS[name]
        out[name] = {"value": value, "target": target, "kind": kind,
                     "met": value <= target if kind == "max" else value >= target, "note": notes.get(name, "")}
    return out


def table(rows: dict[str, dict[str, Any]]) -> str:
    lines = ["| target | measured | target | met |", "|---|---|---|---|"]
    for name, r in rows.items():
        sign = "<=" if r["kind"] == "max" else ">="
        note = f" ({r['note']})" if r.get("note") else ""
        lines.append(f"| {name} | {r['value']:.3g}{note} | {sign} {r['target']:g} | {'yes' if r['met'] else 'NO'} |")
    return "\n".join(lines)
