"""The arm's recorder: every run, by hand too, is recorded unless `record` is false.

The arm's node starts the installed `recorder` executable of this package, found as `ros2 run
qarm_ehgo recorder` finds it (ament index, `lib/qarm_ehgo/recorder`), as a child process:
the arm imports nothing of the recording tooling, and by hand the same recorder runs that
`ros2 run` would start. It passes the namespace, the scenario, `record_dir` and its own pid
(the recorder finishes its bag when the sim dies), and `recorder_nice`, the niceness the recorder adds
to itself once the loop's first message is recorded (it comes up at the sim's priority: niced from its
start, it came up last of a run's processes on two cores, and the run waited for it). The sim
publishes its first state only once the recorder says it has matched every topic of the namespace
that has a publisher (its recorder_status).

In lockstep nothing is lost to a slow recorder, by construction: the recorder's readers keep
every sample (KEEP_ALL), it reports how many of the sim's per-step messages it has taken on
interface.PROGRESS_TOPIC, and the sim does not step while more than interface.BACKLOG of them
are untaken, fewer than its publishers' history holds (qarm_ros.qos.LOOP_DEPTH). A stalled
recorder stalls the loop instead. The nodes answering each state publish with a deeper
history (qarm_ros.qos.answer_qos).
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable, Mapping
from typing import Any

from std_msgs.msg import UInt64MultiArray

from qarm_ros import interface
from qarm_ros.launch import package_executable
from qarm_ros.qos import profile
from qarm_ros.topics import recorder_unmatched, subscription


class RecorderSupervisor:
    """Starts the recorder, says when it matched, and follows its progress (`on_progress` on news)."""

    def __init__(self, node: Any, scenario: str, record_dir: str, nice: int,
                 on_progress: Callable[[], None] = lambda: None, when: Callable[[], float] = lambda: 0.0,
                 loop_qos: str = "reliable") -> None:
        self.node = node
        self.loop_qos = loop_qos  # the recorder takes the loop's streams as the arm offers them
        self.log = node.get_logger()
        self.scenario = scenario
        self.record_dir = record_dir
        self.nice = nice
        self.on_progress = on_progress
        self.when = when  # the arm's time, for saying when the recorder died
        self.state = "off"  # off, running, or how and when it died (the arm's diagnostics say it)
        self.process: subprocess.Popen[bytes] | None = None
        self.slots = interface.progress_topics()
        self.taken: list[int] = [0] * len(self.slots)  # what the recorder says it has taken
        self.status: dict[str, str] = {}  # its recorder_status values
        node.create_subscription(UInt64MultiArray, interface.PROGRESS_TOPIC, self._on_progress, profile("status"))
        subscription(node, "recorder_status", self._on_status)

    def _on_status(self, msg: Any) -> None:
        for st in msg.status:
            if st.name == interface.RECORDER_STATUS:
                self.status = {kv.key: kv.value for kv in st.values}

    def _on_progress(self, msg: UInt64MultiArray) -> None:
        self.taken = [int(v) for v in msg.data]
        self.on_progress()

    def start(self) -> None:
        exe = package_executable("recorder")
        if exe is None:
            self.log.error("the recorder executable of qarm_ehgo is not on AMENT_PREFIX_PATH; running unrecorded")
            return
        cmd = [str(exe), "--ros-args", "-r", f"__ns:={self.node.get_namespace()}",
               "-p", f"scenario:={self.scenario}", "-p", f"parent_pid:={os.getpid()}",
               "-p", f"loop_qos:={self.loop_qos}", "-p", f"nice:={self.nice}"]
        if self.record_dir:
            cmd += ["-p", f"output_dir:={self.record_dir}"]
        self.process = subprocess.Popen(cmd, start_new_session=False)
        self.state = "running"
        self.log.info(f"recorder started (pid {self.process.pid})")

    def ready(self) -> bool:
        """True when no recorder runs, or it says it has matched every topic of the namespace that has
        a publisher (the sim's own among them): none of their first messages goes unrecorded."""
        if not self.alive():
            return True
        return bool(self.status) and not recorder_unmatched(self.node, self.status)

    def backlog(self, published: Mapping[str, int]) -> int:
        """Messages of the sim's per-step topics the running recorder has not taken yet (0 when none runs)."""
        if self.process is None:
            return 0
        return max((published.get(t, 0) - n for t, n in zip(self.slots, self.taken, strict=False)), default=0)

    def alive(self) -> bool:
        """False (once said) when the recorder has died: the loop then runs unrecorded."""
        if self.process is not None and self.process.poll() is not None:
            self.state = f"died (exit code {self.process.returncode}) at sim time {self.when():.3f} s"
            self.log.error(f"recorder {self.state}; running unrecorded")
            self.process = None
        return self.process is not None

    def close(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(2)
            try:
                self.process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
