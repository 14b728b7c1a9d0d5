"""Problems counted by kind and logged at a bounded rate (no rclpy: any logger with warning())."""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from typing import Any


class ThrottledLog:
    """Counts problems by kind and logs each kind at most once per `period` seconds."""

    def __init__(self, logger: Any, period: float = 2.0) -> None:
        self.logger = logger
        self.period = period
        self.counts: Counter[str] = Counter()
        self._last: dict[str, float] = {}

    def __call__(self, kind: str, message: str) -> None:
        self.counts[kind] += 1
        now = time.monotonic()
        if now - self._last.get(kind, -math.inf) >= self.period:
            self._last[kind] = now
            self.logger.warning(f"{message} [{kind}: {self.counts[kind]} so far]")


def leveled(logger: Any) -> Callable[[str, str], None]:
    """`say(level, text)` on an rclpy logger: info, warning or error.

    rclpy fixes a severity per call site, so each level is called from a line of its own.
    """
    def say(level: str, text: str) -> None:
        if level == "error":
            logger.error(text)
        elif level == "warning":
            logger.warning(text)
        else:
            logger.info(text)

    return say
