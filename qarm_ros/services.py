"""Calling the arm's services from another node: the one way to un-pause it, and to wait while spinning."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from std_srvs.srv import SetBool

SpinUntil = Callable[[Callable[[], bool], float, str], None]


def spin_node_until(node: Any, condition: Callable[[], bool], timeout: float, what: str,
                    error: type[Exception] = TimeoutError) -> None:
    """Spin `node` alone until `condition()` holds; `error` naming `what` after `timeout` wall seconds."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise error(f"timed out after {timeout:g} s waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.05)


def set_paused(node: Any, spin_until: SpinUntil, paused: bool = False, timeout: float = 20.0) -> None:
    """Pause or un-pause the arm of `node`'s namespace through its `pause` service.

    `spin_until(condition, timeout, what)` spins whatever executor `node` is in until the condition holds.
    """
    client = node.create_client(SetBool, "pause")
    try:
        spin_until(client.service_is_ready, timeout, "qarm_sim's pause service")
        future = client.call_async(SetBool.Request(data=paused))
        spin_until(future.done, timeout, f"qarm_sim to {'pause' if paused else 'un-pause'}")
    finally:
        node.destroy_client(client)
