"""The node processes of one run: started executables with their logs, their CPU, their faults, their stop.

A node that died is a NodeFault, known at once. One stopped by a signal (state T in /proc) for
FROZEN_S is frozen, a NodeFault too: it is killed, since it can take no signal to stop and the run
cannot go on with it (a shorter stop is a stall the loop rides out: lockstep waits). The
recorder (the arm's child) is killed when frozen for FROZEN_S while the run waits on it
(FrozenRecorders); the arm then reports it dead, and the recording ends there, as for a killed one.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from qarm_ros.launch import package_executable


class ExperimentError(Exception):
    """The experiment could not run to the end; says which node and why."""


FROZEN_S = 5.0  # wall seconds a node may stay stopped (state T) before it is frozen


class RunFault(ExperimentError):
    """The running loop met a fault (a node died or froze, the loop stopped moving): the run stops there, and
    what was recorded is analysed."""

    def line(self, when: str) -> str:
        """The fault in one line, with when it came."""
        return f"{self}, {when}"


class NodeFault(RunFault):
    """A node of the run died or froze (`name`, `how`; `log`: its log file)."""

    def __init__(self, name: str, how: str, log: Path) -> None:
        super().__init__(f"node {name} {how}")
        self.name, self.how, self.log = name, how, log

    def line(self, when: str) -> str:
        return f"{self}, {when} (its log: {self.log})"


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
    stopped_since: float | None = None  # when it was first seen stopped (state T), in this stop

    def tail(self, lines: int = 8) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


def process_state(pid: int) -> str | None:
    """The state letter /proc gives the process (R, S, D, T: stopped, t: traced, Z), or None when it is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def frozen(pid: int) -> bool:
    return process_state(pid) in ("T", "t")


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except (OSError, ValueError):
        return []


def recorder_pids(procs: list[NodeProc]) -> list[int]:
    """The recorders the nodes started (the arm starts its own)."""
    out = []
    for p in procs:
        for child in _children(p.proc.pid):
            try:
                if b"recorder" in Path(f"/proc/{child}/cmdline").read_bytes():
                    out.append(child)
            except OSError:
                pass
    return out


def check_alive(procs: list[NodeProc], now: float | None = None) -> None:
    """NodeFault for a node that died, or that has been stopped (state T) for FROZEN_S (it is killed).
    `now`: monotonic seconds (given by a test)."""
    now = time.monotonic() if now is None else now
    for p in procs:
        code = p.proc.poll()
        if code is not None:
            raise NodeFault(p.name, f"died (exit code {code})", p.log)
        if not frozen(p.proc.pid):
            p.stopped_since = None
        elif p.stopped_since is None:
            p.stopped_since = now
        elif now - p.stopped_since >= FROZEN_S:
            p.proc.kill()
            p.proc.wait()
            raise NodeFault(p.name, f"was frozen (stopped by a signal for {now - p.stopped_since:.0f} s) and is "
                                    "killed", p.log)


def fault_of(procs: list[NodeProc]) -> NodeFault | None:
    """The node that explains a wait that failed: one that died, or is stopped (state T) now; else None."""
    for p in procs:
        code = p.proc.poll()
        if code is not None:
            return NodeFault(p.name, f"died (exit code {code})", p.log)
        if frozen(p.proc.pid):
            return NodeFault(p.name, "is frozen (stopped by a signal)", p.log)
    return None


class FrozenRecorders:
    """The arm's recorder stopped by a signal (state T): killed once it has been for FROZEN_S while the run
    waits on it (start-up, a lockstep loop held for it, the end), said in one line. A recorder stopped while
    the loop runs on without it (no backpressure) is left: it only loses messages, which are counted."""

    def __init__(self) -> None:
        self.since: dict[int, float] = {}

    def check(self, procs: list[NodeProc], waited_on: bool, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        for pid in recorder_pids(procs):
            if not frozen(pid):
                self.since.pop(pid, None)
                continue
            since = self.since.setdefault(pid, now)
            if waited_on and now - since >= FROZEN_S:
                os.kill(pid, signal.SIGKILL)
                sys.stderr.write(f"warning: the recorder (pid {pid}) was frozen (stopped by a signal for "
                                 f"{now - since:.0f} s) while the run waited for it: killed, the recording ends "
                                 "there\n")


def cpu_seconds(pid: int, tid: int | None = None) -> float | None:
    """User + system CPU seconds of process `pid` (or of its thread `tid`) so far, from /proc; None if gone."""
    stat = Path(f"/proc/{pid}/stat") if tid is None else Path(f"/proc/{pid}/task/{tid}/stat")
    try:
        fields = stat.read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def cpu_ns(pid: int) -> int:
    """Nanoseconds on a CPU of every live thread of `pid` so far (/proc schedstat: finer than cpu_seconds'
    clock ticks, for short measurements); 0 if gone."""
    total = 0
    with contextlib.suppress(OSError):
        for task in Path(f"/proc/{pid}/task").iterdir():
            with contextlib.suppress(OSError, ValueError, IndexError):
                total += int((task / "schedstat").read_text().split()[0])
    return total


def cpu_by_node(procs: list[NodeProc]) -> dict[str, float]:
    """CPU seconds used so far by each node process, and by the recorder the sim started."""
    out: dict[str, float] = {}
    for p in procs:
        cpu = cpu_seconds(p.proc.pid)
        if cpu is not None:
            out[p.name] = cpu
        for child in _children(p.proc.pid):
            cpu = cpu_seconds(child)
            if cpu is not None:
                out[f"{p.name}/recorder"] = cpu
    return out


def stop(procs: list[NodeProc], timeout: float = 20.0) -> None:
    """SIGINT to every node and to the recorders they started, at once: a recorder finishes its bag while
    the arm that started it stops (the arm's own SIGINT to it is then a repeat, ignored). A frozen node or
    recorder is killed at once (a signal would wait for it to be continued). Then up to `timeout` for the
    nodes to end, then SIGKILL."""
    for pid in recorder_pids(procs):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL if frozen(pid) else signal.SIGINT)
    for p in procs:
        if p.proc.poll() is None:
            p.proc.send_signal(signal.SIGKILL if frozen(p.proc.pid) else signal.SIGINT)
    end = time.monotonic() + timeout
    for p in procs:
        try:
            p.proc.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.proc.kill()
            p.proc.wait()


def wait_gone(pids: list[int], timeout: float = 15.0) -> None:
    """Until the processes `pids` (not our children) have ended, up to `timeout`; then SIGKILL."""
    end = time.monotonic() + timeout
    while any(process_state(p) not in (None, "Z") for p in pids) and time.monotonic() < end:
        time.sleep(0.05)
    for pid in pids:
        if process_state(pid) not in (None, "Z"):
            os.kill(pid, signal.SIGKILL)
