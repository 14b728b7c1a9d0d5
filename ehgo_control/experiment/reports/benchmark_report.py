"""The benchmark's report: docs/benchmarks/latest.json (figures, commit, machine, date) and the
performance table of docs/performance.md generated from that file alone."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

from ehgo_control.experiment.reports.benchmark.step_cost import table as step_table
from ehgo_control.experiment.reports.benchmark.targets import table as targets_table
from ehgo_control.experiment.reports.docs_blocks import replace_block
from qarm_ros.provenance import docs_dir, git_commit

BEGIN, END = "<!-- perf:begin -->", "<!-- perf:end -->"
TARGETS_BEGIN, TARGETS_END = "<!-- targets:begin -->", "<!-- targets:end -->"


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _cpu(run: dict[str, Any]) -> str:
    return ", ".join(f"{k[4:]} {v:.2f}" for k, v in run.items() if k.startswith("cpu_"))


def _cpu_per_step(run: dict[str, Any]) -> float:
    """Microseconds of CPU per control step, all of a loop's processes together."""
    return 1e6 * sum(v for k, v in run.items() if k.startswith("cpu_")) / run["steps_per_s"]


def performance_table(b: dict[str, Any]) -> str:
    c, lp, rec, rd, ec, mc = b["cores"], b["loops"], b["recorder"], b["reading"], b["echo"], b["monte_carlo"]
    pl, ps, cl = lp["processes_lockstep"], lp["processes_lockstep_single"], lp["composed_lockstep"]
    pn = lp["processes_lockstep_no_backpressure"]
    p5, p5s, c5 = lp["processes_wall_500hz"], lp["processes_wall_500hz_single"], lp["composed_wall_500hz"]
    p5r = lp["processes_wall_500hz_fifo50"]
    p1, c1 = lp["processes_wall_1000hz"], lp["composed_wall_1000hz"]
    rows = [
        ("controller compute, 4 joints (EHGO + law)", f"{c['controller_step_us']:.1f} us/step", "", "< 20 us"),
        ("sim step (4 MuJoCo substeps + sensors)", f"{c['sim_step_us']:.1f} us/step", "", ""),
        ("circle reference point (IK, Jacobian solves)", f"{c['circle_reference_us']:.1f} us", "", ""),
        ("batch mode, one run of 4 s (sim + controller, reference table built once; each side timed whole, "
         "set-up and table included)",
         f"x{c['batch_sampled_reference_real_time_factor']:.1f} real time",
         f"reference evaluated every step: x{c['batch_real_time_factor']:.1f}", "x100"),
        ("batch sweep, 16 runs of 4 s stepped as one (run_sweep, one process)",
         f"x{c['sweep_real_time_factor']:.1f} real time in total (32 runs: x{c['sweep_32_real_time_factor']:.1f})",
         f"the same 16 runs (same epsilons) one by one (run_batch), each paying for its table: "
         f"x{c['sweep_one_by_one_real_time_factor']:.1f}", "x100"),
        (f"Monte-Carlo, {mc['twins']:.0f} twins x {mc['sim_s_per_twin']:g} s, EHGO (scripts/robustness, chunks "
         f"of 16 by run_sweep), {mc['workers']:.0f} workers",
         f"Dask LocalCluster: {mc['cluster_twin_s_per_s']:.0f} twin-s/s, {_pct(mc['dask_overhead_vs_pool'])} "
         f"slower than the plain pool (start-up {mc['cluster_start_s']:.1f} s, apart; results "
         f"{'identical to one process' if mc['identical'] else 'DIFFERENT from one process'})",
         f"one process: {mc['in_process_twin_s_per_s']:.0f} twin-s/s; a plain process pool: "
         f"{mc['pool_twin_s_per_s']:.0f} twin-s/s (this machine's own 2-process scaling)", "Dask overhead < 25 %"),
        ("lockstep, 3 node processes (+ recorder), EventsExecutor",
         f"{pl['steps_per_s']:.0f} steps/s, x{pl['real_time_factor']:.2f} real time",
         f"SingleThreadedExecutor: {ps['steps_per_s']:.0f} steps/s, x{ps['real_time_factor']:.2f}", "x5"),
        ("lockstep backpressure (the sim holds while the recorder is 75 messages behind: nothing lost)",
         f"x{pl['real_time_factor']:.2f} real time with it", f"without (record_backpressure false): "
         f"x{pn['real_time_factor']:.2f}, same run", ""),
        *([("drawing: robot_markers at 30 Hz (FK of every geom, the MarkerArray, its publish), per control step",
            f"{vw['draw_us_per_step']:.0f} us per step ({vw['draw_us']:.0f} us every "
            f"{vw['draw_us'] / vw['draw_us_per_step']:.0f}th): "
            f"{_pct(vw['draw_share_of_step'])} of the lockstep step ({1e6 / pl['steps_per_s']:.0f} us)",
            f"end to end, medians of {vw['repeats']:.0f} interleaved lockstep runs: "
            f"x{vw['with_markers_real_time_factor']:.2f} with, "
            f"x{vw['no_markers_real_time_factor']:.2f} without (markers_rate_hz 0), "
            f"x{vw['no_markers_no_sigma_true_real_time_factor']:.2f} without sigma_true too; one variant's runs "
            f"spread by up to x{max(v for k, v in vw.items() if k.endswith('_spread')):.2f}", "< 5 %")]
          if (vw := b.get("viewing")) else []),
        ("floor: a bare JointState echo between two processes (no work, no recorder)",
         f"{ec['round_trips_per_s']:.0f} round trips/s: at most x{ec['round_trips_per_s'] / 500:.1f} at 500 Hz",
         "one lockstep step needs at least one such round trip", ""),
        ("CPU per lockstep step, summed over the processes",
         f"{_cpu_per_step(pl):.0f} us (3 processes), {_cpu_per_step(cl):.0f} us (composed)",
         "x5 at 500 Hz leaves 2 cores x 400 us = 800 us per step", ""),
        ("lockstep, composed (`closed_loop`, one EventsExecutor, + recorder)",
         f"{cl['steps_per_s']:.0f} steps/s, x{cl['real_time_factor']:.2f} real time", "", "x5"),
        ("lockstep command latency (state sent to its command sent)",
         f"processes: median {pl['latency_ms_median']:.2f} ms, p99 {pl['latency_ms_p99']:.1f} ms",
         f"composed: median {cl['latency_ms_median']:.2f} ms, p99 {cl['latency_ms_p99']:.1f} ms", ""),
        ("CPU per process in lockstep (share of a core)", _cpu(pl), f"composed: {_cpu(cl)}", ""),
        ("wall clock 500 Hz, 3 processes: late commands",
         f"{_pct(p5['late_fraction'])} (latency median {p5['latency_ms_median']:.2f} ms, "
         f"p99 {p5['latency_ms_p99']:.1f} ms)", f"SingleThreadedExecutor: {_pct(p5s['late_fraction'])}", "< 1 %"),
        ("wall clock 500 Hz, 3 processes, sim and controller at realtime_priority 50 (SCHED_FIFO)",
         f"{_pct(p5r['late_fraction'])} late (latency median {p5r['latency_ms_median']:.2f} ms, "
         f"p99 {p5r['latency_ms_p99']:.1f} ms)", f"default scheduling, same run: {_pct(p5['late_fraction'])}", ""),
        ("wall clock 500 Hz, composed: late commands",
         f"{_pct(c5['late_fraction'])} (latency median {c5['latency_ms_median']:.2f} ms, "
         f"p99 {c5['latency_ms_p99']:.1f} ms)", "", "< 1 %"),
        ("wall clock 1 kHz: late commands", f"composed {_pct(c1['late_fraction'])}",
         f"3 processes: {_pct(p1['late_fraction'])}", ""),
        ("recorder without loss", f"{rec['messages_recorded']:.0f} of {rec['messages_sent']:.0f} recorded "
         "(offered at 500, 2000 and 5000 msg/s)",
         f"its CPU in the 500 Hz wall-clock run (all topics): {p5.get('cpu_qarm_sim/recorder', float('nan')):.2f} "
         "of a core", "every message at 500 Hz"),
        ("reading JointState from MCAP into numpy", f"{rd['raw_view_msgs_per_s'] / 1000:.0f}k msg/s (raw view)",
         f"rosbags deserialisation: {rd['rosbags_msgs_per_s'] / 1000:.0f}k msg/s", "200k/s"),
    ]
    lines = ["| what | measured | baseline in the same run | target |", "|---|---|---|---|"]
    lines += [f"| {a} | {m} | {bl} | {t} |" for a, m, bl, t in rows]
    return "\n".join(lines)


def update_docs(b: dict[str, Any], docs: Path | None = None) -> None:
    """Store `b` with its provenance, then regenerate docs/performance.md's tables from the stored files.

    A --full run is docs/benchmarks/latest.json (the figures' table); any run's targets are
    docs/benchmarks/targets.json (the table of where the user waits).
    """
    docs = docs or docs_dir()
    record = {"provenance": provenance(), "results": b}
    (docs / "benchmarks").mkdir(parents=True, exist_ok=True)
    if b.get("full"):
        (docs / "benchmarks" / "latest.json").write_text(json.dumps(record, indent=2) + "\n")
        write_table(docs)
    if "targets" in b:
        (docs / "benchmarks" / "targets.json").write_text(json.dumps(record, indent=2) + "\n")
        write_targets(docs)


def write_targets(docs: Path | None = None) -> None:
    """docs/performance.md's table of targets, from docs/benchmarks/targets.json alone."""
    docs = docs or docs_dir()
    record = json.loads((docs / "benchmarks" / "targets.json").read_text())
    prov, res = record["provenance"], record["results"]
    kind = "--full" if res.get("full") else "the default"
    ur = res.get("user_run", {})
    runs = len(ur.get("runs", [])) or 1
    split = (f" run_experiment{f', the median of {runs} runs' if runs > 1 else ''}: {ur['run_wall_s']:.1f} s = "
             f"start-up {ur['start_up_s']:.1f} + stepping {ur['stepping_s']:.1f} + stop, analysis and figures "
             f"{ur['after_stepping_s']:.1f}; analyze_run of it {ur['analyze_run_s']:.1f} s." if ur else "")
    stamp = (f"From `docs/benchmarks/targets.json`: `scripts/benchmark` ({kind}), commit "
             f"{prov['git_commit'][:12]}, {prov['date']}, {prov['cores']} cores.{split}")
    text = f"{stamp}\n\n{targets_table(res['targets'])}"
    if "step" in res:
        floor = res.get("echo", {}).get("round_trips_per_s")
        text += f"\n\nThe lockstep step (processes), split (step_cost.py):\n\n{step_table(res['step'], floor)}"
    replace_block(docs / "performance.md", TARGETS_BEGIN, TARGETS_END, text)


def write_table(docs: Path | None = None) -> None:
    """docs/performance.md's table, from docs/benchmarks/latest.json alone."""
    docs = docs or docs_dir()
    record = json.loads((docs / "benchmarks" / "latest.json").read_text())
    page = docs / "performance.md"
    prov = record["provenance"]
    stamp = (f"From `docs/benchmarks/latest.json`: commit {prov['git_commit'][:12]}, {prov['date']}, "
             f"{prov['cores']} cores ({prov['cpu']}).")
    replace_block(page, BEGIN, END, f"{stamp}\n\n{performance_table(record['results'])}")
    print(f"performance table updated ({page})")


def provenance() -> dict[str, Any]:
    import datetime as dt
    import platform

    cpu = platform.processor() or "unknown"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return {"git_commit": git_commit(), "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "cores": os.cpu_count(), "cpu": cpu, "python": platform.python_version()}
