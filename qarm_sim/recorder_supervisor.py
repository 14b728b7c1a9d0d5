"""The sim's recorder: every run, by hand too, is recorded unless `record` is false.

The sim starts the installed `recorder` executable of this package, found as `ros2 run
qarm_ehgo recorder` finds it (ament index, `lib/qarm_ehgo/recorder`), as a child process:
the arm imports nothing of the recording tooling, and by hand the same recorder runs that
`ros2 run` would start. It passes the namespace, the scenario, `record_dir` and its own pid
(the recorder finishes its bag when the sim dies), and nices it by `recorder_nice`. The sim
publishes its first state only once the recorder has matched every topic the sim publishes.

In lockstep nothing is lost to a slow recorder, by construction: the recorder's readers keep
every sample (KEEP_ALL), it reports how many of the sim's per-step messages it has taken on
PROGRESS_TOPIC, and the sim does not step while more than BACKLOG of them are untaken, fewer
than its publishers' history holds (100). A stalled recorder stalls the loop instead. The
nodes answering each state publish with a deeper history (ros_common.answer_qos).
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Sequence
from typing import Any

from qarm_sim.ros_common import package_executable

PROGRESS_TOPIC = "recorder_progress"  # std_msgs/UInt64MultiArray: taken counts of PROGRESS_OF
PROGRESS_OF = ("joint_states", "ground_truth", "pwm_duty", "/clock")  # the sim's per-step topics (relative or absolute)
PROGRESS_EVERY = 25  # the recorder reports every this many of them taken (all topics together)
BACKLOG = 75  # lockstep holds while more than this are untaken; below the publishers' depth (100)


class RecorderSupervisor:
    def __init__(self, node: Any, scenario: str, record_dir: str, nice: int) -> None:
        self.node = node
        self.scenario = scenario
        self.record_dir = record_dir
        self.nice = nice
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        exe = package_executable("recorder")
        log = self.node.get_logger()
        if exe is None:
            log.error("the recorder executable of qarm_ehgo is not on AMENT_PREFIX_PATH; running unrecorded")
            return
        cmd = [str(exe), "--ros-args", "-r", f"__ns:={self.node.get_namespace()}",
               "-p", f"scenario:={self.scenario}", "-p", f"parent_pid:={os.getpid()}"]
        if self.record_dir:
            cmd += ["-p", f"output_dir:={self.record_dir}"]
        nice = self.nice
        lower = (lambda: os.nice(nice)) if nice else None  # runs in the child, before exec
        self.process = subprocess.Popen(cmd, start_new_session=False, preexec_fn=lower)
        log.info(f"recorder started (pid {self.process.pid})")

    def ready(self, publishers: Sequence[Any]) -> bool:
        """True when no recorder runs, or it has subscribed to every one of `publishers`."""
        if self.process is None:
            return True
        if self.process.poll() is not None:
            self.node.get_logger().error(f"recorder exited with code {self.process.returncode}; running unrecorded")
            self.process = None
            return True
        for pub in publishers:
            infos = self.node.get_subscriptions_info_by_topic(pub.topic_name)
            if not any(i.node_name == "recorder" for i in infos):
                return False
        return True

    def backlog(self, published: dict[str, int], taken: Sequence[int]) -> int:
        """Messages of PROGRESS_OF the running recorder has not taken yet (0 when none runs)."""
        if self.process is None:
            return 0
        return max((published.get(t, 0) - n for t, n in zip(PROGRESS_OF, taken, strict=False)), default=0)

    def alive(self) -> bool:
        """False (once said) when the recorder has died: the loop then runs unrecorded."""
        if self.process is not None and self.process.poll() is not None:
            self.node.get_logger().error(f"recorder exited with code {self.process.returncode}; running unrecorded")
            self.process = None
        return self.process is not None

    def close(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(2)
            try:
                self.process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
