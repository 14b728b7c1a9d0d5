"""Helpers for tests that run nodes in an rclpy executor in the test process."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from rclpy.parameter import Parameter

CONFIG = Path(__file__).resolve().parents[1] / "config"


def overrides(file: str | None, node: str, **extra: Any) -> list[Parameter]:
    values: dict[str, Any] = {}
    if file:
        data = yaml.safe_load((CONFIG / file).read_text())
        values.update(data[f"/**/{node}"]["ros__parameters"])
    values.update(extra)
    return [Parameter(k, value=v) for k, v in values.items()]


def spin_until(executor: Any, condition: Callable[[], bool], timeout: float = 30.0, what: str = "") -> None:
    """Spin until `condition()` holds; fail with `what` after `timeout` wall seconds."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout} s waiting for {what or condition}")
        executor.spin_once(timeout_sec=0.01)


def wait_matched(executor: Any, pub_or_sub: Any, count: int = 1, timeout: float = 20.0) -> None:
    get = getattr(pub_or_sub, "get_subscription_count", None) or pub_or_sub.get_publisher_count
    spin_until(executor, lambda: get() >= count, timeout, f"{count} match(es) on {pub_or_sub.topic_name}")
