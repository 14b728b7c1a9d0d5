"""The executor a node spins in, and the spin loop itself."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor

from qarm_ros.errors import UserError
from qarm_ros.lean_executor import LeanExecutor

EXECUTORS = ("events", "lean", "single")


def make_executor(kind: str | None = None, raw: bool = False) -> Any:
    """The executor a node runs in: `kind`, else $QARM_EXECUTOR, else "events".

    events: rclpy's EventsExecutor (lowest latency and CPU, measured by scripts/benchmark);
    lean: qarm_ros.lean_executor.LeanExecutor; single: rclpy's SingleThreadedExecutor.
    A node with raw (serialized) subscriptions, `raw=True`, gets "lean" instead of
    "events": rclpy 7.1.6's EventsExecutor fails on them ("null argument to internal routine").
    """
    kind = kind or os.environ.get("QARM_EXECUTOR", "") or "events"
    if kind not in EXECUTORS:
        raise UserError(f"QARM_EXECUTOR must be one of {EXECUTORS}, got {kind!r}")
    if kind == "events" and raw:
        kind = "lean"
    if kind == "events":
        return EventsExecutor()
    if kind == "lean":
        return LeanExecutor()
    return SingleThreadedExecutor()


STOP_PERIOD_S = 0.02  # a node sees SIGINT within this (its handler runs when a wait returns)


def spin(executor: Any, period: float = STOP_PERIOD_S, stop: Callable[[], bool] = lambda: False) -> None:
    """Run callbacks until shutdown or `stop()`, waking at least every `period` s.

    A loop of spin_once rather than spin(): the EventsExecutor of rclpy 7.1.6 busy-loops
    in spin() without firing timers or seeing SIGINT, while its spin_once behaves.
    """
    context = executor.context
    while rclpy.ok(context=context) and not stop():
        executor.spin_once(timeout_sec=period)
