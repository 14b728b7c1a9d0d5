"""The suite's one set of fixtures and helpers: the checkout (REPO), run_experiment (RUN), and `ros`:
rclpy with one single-threaded executor (the package's harness, the plugin's `qarm_ros`).

Tests are grouped: unit/ (no DDS), ros/ (nodes in an rclpy executor in the test process), e2e/
(the executables and scripts as a user runs them). DDS isolation (own domain id, localhost only)
comes from the package's pytest plugin, loaded through its pytest11 entry point.
"""

from __future__ import annotations

import json
import os
import sys
import time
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
    config.stash[_STARTED] = time.time()


_STARTED = pytest.StashKey[float]()


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """A whole suite (no selection, not an xdist worker) leaves its wall time in runs/suite_time.json,
    the benchmark's suite row (ehgo_control.experiment.reports.benchmark.targets)."""
    config = session.config
    opt = config.option
    whole = not (opt.collectonly or opt.keyword or opt.markexpr) and config.args == config.getini("testpaths")
    if hasattr(config, "workerinput") or not whole or _STARTED not in config.stash:
        return
    from ehgo_control.experiment.reports.benchmark.targets import SUITE_TIME
    from qarm_ros.provenance import git_commit

    record = {"wall_s": time.time() - config.stash[_STARTED], "exit_status": int(exitstatus),
              "collected": session.testscollected, "failed": session.testsfailed,
              "workers": int(getattr(config.option, "numprocesses", 0) or 1), "commit": git_commit(REPO),
              "loaded": os.environ.get("QARM_CI_LOADED", "") == "1", "date": time.strftime("%Y-%m-%d %H:%M UTC",
                                                                                          time.gmtime())}
    (REPO / "runs").mkdir(exist_ok=True)
    (REPO / "runs" / SUITE_TIME).write_text(json.dumps(record, indent=2) + "\n")


@pytest.fixture
def ros(qarm_ros: Any) -> Any:
    """rclpy and a single-threaded executor (harness.Ros: add, spin_until, wait_matched, call, reset)."""
    return qarm_ros


class RunWatch:
    """Follows a run from the test process, as the runner does: the arm's sim time (its diagnostics)
    and the recorder's counts (recorder_status). Waits spin `ros` (harness.Ros)."""

    def __init__(self, ros: Any, namespace: str = "qarm") -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from qarm_ros.interface import RECORDER_STATUS, SIM_STATUS

        self.ros = ros
        self.sim: dict[str, str] = {}
        self.recorder: dict[str, str] = {}
        node = ros.add(Node("run_watch", namespace=namespace))

        def on_diag(msg: Any) -> None:
            for st in msg.status:
                if st.name == SIM_STATUS:
                    self.sim = {kv.key: kv.value for kv in st.values}

        def on_rec(msg: Any) -> None:
            for st in msg.status:
                if st.name == RECORDER_STATUS:
                    self.recorder = {kv.key: kv.value for kv in st.values}

        node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
        node.create_subscription(DiagnosticArray, "recorder_status", on_rec, 10)

    @property
    def sim_time(self) -> float:
        return float(self.sim.get("sim_time", "0"))

    def until_sim_time(self, t: float, proc: Any, timeout: float = 120.0) -> None:
        """Spin until the arm says its sim time reached `t`; fail (with its stderr) if `proc` ends first."""
        def reached() -> bool:
            assert proc.poll() is None, proc.communicate()[1][-2000:]
            return self.sim_time >= t

        self.ros.spin_until(reached, timeout, f"sim time {t} s")
