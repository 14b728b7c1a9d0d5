"""The suite's one set of fixtures and helpers: the checkout (REPO), run_experiment (RUN), and `ros`:
rclpy with one single-threaded executor (the package's harness, the plugin's `qarm_ros`).

Tests are grouped: unit/ (no DDS), ros/ (nodes in an rclpy executor in the test process), e2e/
(the executables and scripts as a user runs them). DDS isolation (own domain id, localhost only)
comes from the package's pytest plugin, loaded through its pytest11 entry point.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
RUN = str(REPO / "scripts" / "run_experiment")

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config: pytest.Config) -> None:
    if not config.pluginmanager.has_plugin("qarm_ehgo"):
        raise RuntimeError("the qarm_ehgo pytest plugin is not loaded: install the package (scripts/setup_env)")


@pytest.fixture
def ros(qarm_ros: Any) -> Any:
    """rclpy and a single-threaded executor (harness.Ros: add, spin_until, wait_matched, call, reset)."""
    return qarm_ros
