"""The node processes of one run: started executables with their logs, their CPU, their stop."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from qarm_ros.launch import package_executable


class ExperimentError(Exception):
    """The experiment could not run to the end; says which node and why."""


def find_executable(exe: str) -> Path:
    """`exe` of this package, found as ros2run finds it (see qarm_ros.launch.package_executable)."""
    path = package_executable(exe)
    if path is None:
        raise ExperimentError(f"executable {exe!r} of package qarm_ehgo not found on AMENT_PREFIX_PATH "
                              "(run ./scripts/run_experiment, which installs the package)")
    return path


@dataclass
class NodeProc:
    name: str
    proc: subprocess.Popen[bytes]
    log: Path
    stopped: bool = False

    def tail(self, lines: int = 8) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


def check_alive(procs: list[NodeProc]) -> None:
    for p in procs:
        code = p.proc.poll()
        if code is not None:
            raise ExperimentError(f"node {p.name} died (exit code {code}); last log lines ({p.log}):\n{p.tail()}")


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process `pid` so far, from /proc; None if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def cpu_by_node(procs: list[NodeProc]) -> dict[str, float]:
    """CPU seconds used so far by each node process, and by the recorder the sim started."""
    out: dict[str, float] = {}
    for p in procs:
        cpu = cpu_seconds(p.proc.pid)
        if cpu is not None:
            out[p.name] = cpu
        try:
            children = Path(f"/proc/{p.proc.pid}/task/{p.proc.pid}/children").read_text().split()
        except OSError:
            children = []
        for child in children:
            cpu = cpu_seconds(int(child))
            if cpu is not None:
                out[f"{p.name}/recorder"] = cpu
    return out


def stop(procs: list[NodeProc], timeout: float = 20.0) -> None:
    for p in procs:
        if p.proc.poll() is None:
            p.proc.send_signal(signal.SIGINT)
    end = time.monotonic() + timeout
    for p in procs:
        try:
            p.proc.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.proc.kill()
            p.proc.wait()
