"""Benchmark: the closed loop through DDS, as run_experiment runs it (layouts, executors, clocks),
and what drawing the arm costs it."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import rclpy
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from ehgo_control import scenarios
from ehgo_control.experiment.run.runner import CPU_FILE, RunSpec, run_one
from ehgo_control.recording.mcap_files import bag_files
from qarm_ros.stamps import stamp_to_ns
from qarm_ros.topics import publisher
from qarm_sim.node.visuals import RobotVisuals


def _loop_timing(folder: Path) -> tuple[float, dict[str, float]]:
    """One pass over a run's bag: the stepping span (s) and the command latency figures.

    Span: recorder receive times of the states after t = 0 (t = 0 goes out while paused).
    Latency: a state's send time to the send time of the command answering it; both are
    DDS source timestamps (the bag's publish_time), so the recorder's delays do not enter.
    """
    received: list[int] = []
    sent: dict[int, int] = {}
    got: dict[int, int] = {}
    with open(bag_files(folder)[0], "rb") as f:  # a short run: one file
        for _s, ch, msg in make_reader(f).iter_messages(topics=["/qarm/joint_states", "/qarm/joint_effort_cmd"]):
            stamp = stamp_to_ns(deserialize_message(msg.data, JointState).header.stamp)
            if stamp == 0:
                continue
            if ch.topic.endswith("joint_states"):
                received.append(msg.log_time)
                sent.setdefault(stamp, msg.publish_time)
            else:
                got.setdefault(stamp, msg.publish_time)
    span = (max(received) - min(received)) * 1e-9
    lat = np.array([got[s] - sent[s] for s in got if s in sent], dtype=float) * 1e-6
    if lat.size == 0:
        return span, {}
    return span, {"latency_ms_median": float(np.median(lat)), "latency_ms_p99": float(np.percentile(lat, 99)),
                  "latency_ms_max": float(lat.max())}


def _loop_run(tmp: Path, label: str, clock: str, rate: float, composed: bool, executor: str,
              realtime: int = 0, backpressure: bool = True, sim: dict[str, Any] | None = None,
              controller: dict[str, Any] | None = None) -> dict[str, Any]:
    """One closed loop through DDS (nominal scenario), as run_experiment runs it; its figures."""
    scen = scenarios.load("nominal")
    seconds = 4.0 if clock == "lockstep" else 3.0
    extra = {"control_rate_hz": rate, "physics_rate_hz": 4 * rate}
    spec = RunSpec(scen, "tuned", seconds, clock, out=tmp / label, progress=False, composed=composed,
                   extra_sim={**extra, "realtime_priority": realtime, "record_backpressure": backpressure,
                              **(sim or {})},
                   extra_controller={"realtime_priority": realtime, **(controller or {})})
    spec.scenario = scenarios.Scenario(**{**scen.__dict__, "trajectory": {"control_rate_hz": rate}})
    with mock.patch.dict(os.environ, {"QARM_EXECUTOR": executor}):
        t0 = time.monotonic()
        folder, m = run_one(spec)
    total = round(seconds * rate)
    steps = total - m["ticks_before_first_command"]  # the ticks the controller had to answer
    span, latency = _loop_timing(folder)
    per_step = span / (total - 1)
    cpu = json.loads((folder / CPU_FILE).read_text())["cpu_share"]
    return {"steps_per_s": 1.0 / per_step, "real_time_factor": 1.0 / (rate * per_step),
            "wall_incl_startup_s": time.monotonic() - t0,
            "late_fraction": m["late_commands"] / steps, "late_commands": m["late_commands"],
            "ticks_before_first_command": m["ticks_before_first_command"],
            **latency, **{f"cpu_{k}": v for k, v in cpu.items()}}


LOOPS: dict[str, tuple[Any, ...]] = {  # label: (clock, rate, composed, executor[, priority[, backpressure]])
    "processes_lockstep": ("lockstep", 500.0, False, "events"),
    "processes_lockstep_no_backpressure": ("lockstep", 500.0, False, "events", 0, False),
    "processes_lockstep_single": ("lockstep", 500.0, False, "single"),
    "composed_lockstep": ("lockstep", 500.0, True, "events"),
    "processes_wall_500hz": ("wall", 500.0, False, "events"),
    "processes_wall_500hz_single": ("wall", 500.0, False, "single"),
    "processes_wall_500hz_fifo50": ("wall", 500.0, False, "events", 50),
    "composed_wall_500hz": ("wall", 500.0, True, "events"),
    "processes_wall_1000hz": ("wall", 1000.0, False, "events"),
    "composed_wall_1000hz": ("wall", 1000.0, True, "events"),
}


def bench_loops(tmp: Path) -> dict[str, Any]:
    """The closed loop through DDS: layouts (processes, composed) and executors, same run."""
    return {label: _loop_run(tmp, label, *cfg) for label, cfg in LOOPS.items()}


VIEWING: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {  # label: (sim, controller) parameters
    "with_markers": ({}, {}),
    "no_markers": ({"markers_rate_hz": 0.0}, {}),
    "no_markers_no_sigma_true": ({"markers_rate_hz": 0.0}, {"publish_sigma_true": False}),
}


def _draw_us(publishes: int = 300) -> tuple[float, int]:
    """Wall us of one robot_markers update (FK of every geom, the message, its publish) in steady
    state, and every how many control steps it comes."""
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = Node("bench_draw", namespace="qarm", context=context)
        visuals = RobotVisuals(node, lambda name: publisher(node, name), 30.0, 8.0, 500.0)
        visuals.reference_q = [0.1, 0.2, -0.3]
        q = np.array([0.1, 0.2, -0.3, 0.0])
        for k in range(2 * publishes):  # the trails fill up first
            visuals.after_state(k * visuals.every, k * 2_000_000, q)
        t0 = time.perf_counter()
        for k in range(publishes):
            visuals.after_state(k * visuals.every, k * 2_000_000, q)
        per_draw = (time.perf_counter() - t0) / publishes
        node.destroy_node()
        return 1e6 * per_draw, visuals.every
    finally:
        rclpy.shutdown(context=context)


def bench_viewing(tmp: Path, loop_step_us: float, repeats: int = 5) -> dict[str, float]:
    """What drawing costs the lockstep loop, two ways.

    Direct: the time of one robot_markers update (at 30 Hz, every 17th step) per control step,
    against the loop's step time in this run (processes_lockstep). End to end: lockstep runs with
    markers (and sigma_true) on and off, interleaved `repeats` times; their medians. On this VM the
    end-to-end spread between runs of one variant is larger than the effect.
    """
    draw, every = _draw_us()
    rtf: dict[str, list[float]] = {k: [] for k in VIEWING}
    for i in range(repeats):
        for label, (sim, ctl) in VIEWING.items():
            run = _loop_run(tmp, f"viewing_{label}_{i}", "lockstep", 500.0, False, "events", sim=sim, controller=ctl)
            rtf[label].append(run["real_time_factor"])
    med = {k: float(np.median(v)) for k, v in rtf.items()}
    return {"draw_us": draw, "draw_us_per_step": draw / every, "draw_share_of_step": draw / every / loop_step_us,
            **{f"{k}_real_time_factor": v for k, v in med.items()},
            **{f"{k}_real_time_factor_spread": float(np.max(v) - np.min(v)) for k, v in rtf.items()},
            "markers_cost": 1.0 - med["with_markers"] / med["no_markers"],
            "markers_and_sigma_true_cost": 1.0 - med["with_markers"] / med["no_markers_no_sigma_true"],
            "repeats": float(repeats)}
