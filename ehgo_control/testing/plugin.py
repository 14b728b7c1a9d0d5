"""pytest plugin `qarm_ehgo` (a pytest11 entry point): fixtures for testing a QArm controller.

Installed with the package, so any project that installs qarm_ehgo gets, with no copying:
- a private DDS graph for the session: a random ROS_DOMAIN_ID with localhost-only discovery,
  set before rclpy starts (unless QARM_TEST_KEEP_DOMAIN=1 keeps the caller's); under pytest-xdist
  each worker its own, the session's plus the worker's number (distinct, within 1..100);
- `qarm_ros`: rclpy up with one executor (harness.Ros: add, spin_until, wait_matched);
- `qarm_loop`: runs a scenario in lockstep around a controller and returns its samples and
  analyze_run's metrics: ``res = qarm_loop(MyController(), scenario="disturbance", seconds=3)``;
- `qarm_disturb`: sends a disturbance to the running sim.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

import pytest


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get("QARM_TEST_KEEP_DOMAIN") == "1":
        return
    from qarm_ros.transport import isolated_env, worker_domain  # loaded by every pytest run: kept light

    # A pytest-xdist worker (config.workerinput, set before this hook) inherited the session's domain;
    # a pytest started by a test inherits a worker's environment but is no worker: a domain of its own.
    worker = getattr(config, "workerinput", {}).get("workerid")
    if worker is not None and "ROS_DOMAIN_ID" in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(worker_domain(int(os.environ["ROS_DOMAIN_ID"]), worker, 1, 100))
        isolated_env(os.environ, 1, 100)
        return
    inside = int(os.environ["ROS_DOMAIN_ID"]) if os.environ.get("PYTEST_XDIST_WORKER") else None
    isolated_env(os.environ, 1, 100, keep_domain=False)
    while inside is not None and min(d := abs(int(os.environ["ROS_DOMAIN_ID"]) - inside), 100 - d) <= 5:
        isolated_env(os.environ, 1, 100, keep_domain=False)  # clear of the session's workers' domains


@pytest.fixture
def qarm_ros() -> Iterator[Any]:
    """rclpy and a single-threaded executor for one test; every node added is destroyed after it."""
    from ehgo_control.testing.harness import ros_session  # rclpy and MuJoCo: loaded when a fixture is used

    with ros_session() as ros:
        yield ros


@pytest.fixture
def qarm_loop(qarm_ros: Any) -> Callable[..., Any]:
    """Call it with a controller (a mode name such as "ehgo", a Node, or a callable making one) and
    scenario=, gains=, seconds=: it returns a LoopResult (run: the aligned samples; metrics: as analyze_run)."""
    from ehgo_control.testing.harness import closed_loop  # rclpy and MuJoCo: loaded when a fixture is used

    def run(controller: Any = "ehgo", **kwargs: Any) -> Any:
        return closed_loop(qarm_ros, controller, **kwargs)

    return run


@pytest.fixture
def qarm_disturb(qarm_ros: Any) -> Callable[..., None]:
    """Call it with per-joint amplitudes (and frequency=, phase=) to disturb the sim of this test."""
    from ehgo_control.testing.harness import inject_disturbance  # rclpy: loaded when a fixture is used

    def disturb(amplitude: list[float], **kwargs: Any) -> None:
        inject_disturbance(qarm_ros, amplitude, **kwargs)

    return disturb
