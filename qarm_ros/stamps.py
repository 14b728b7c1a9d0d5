"""builtin_interfaces/Time stamps as integer nanoseconds (sim time is the only time base)."""

from __future__ import annotations

from typing import Any

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """A builtin_interfaces Time (or Duration) in nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def set_stamp(stamp: Any, ns: int) -> None:
    """Write `ns` into a builtin_interfaces/Time in place (publishers reuse their messages)."""
    stamp.sec = ns // NS_PER_S
    stamp.nanosec = ns % NS_PER_S


def ns_to_stamp(ns: int) -> Any:
    from builtin_interfaces.msg import Time

    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)
