"""The runner's view of a run's ROS graph, and the phases of a run that wait on it.

`GraphWatcher` is the runner's own rclpy node: it reads the arm's diagnostics, the
controller's status and the recorder's status (low-rate topics only: each reader of a
per-step topic costs the loop's publishers). What must be matched before the clock starts,
and what the recorder must hold before the run stops, derive from the wire interface
(qarm_ros.interface). The `wait_*` functions are the phases: graph up, first answer, sim time
at its end, bag complete.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from ehgo_control.experiment.run.procs import (
    FROZEN_S,
    ExperimentError,
    FrozenRecorders,
    NodeProc,
    RunFault,
    check_alive,
)
from qarm_ros import interface
from qarm_ros.interface import (
    ARM,
    CONTROLLER,
    CONTROLLER_STATUS,
    RECORDER,
    RECORDER_STATUS,
    SIM_STATUS,
    STAMP_KEY,
    STAMPS_KEY,
    STOPPED_KEY,
    TRAJECTORY,
    full_name,
)
from qarm_ros.services import set_paused, spin_node_until
from qarm_ros.topics import recorder_unmatched, subscription


class GraphWatcher:
    """An rclpy node of the runner: graph matching, progress, the recorder's counts."""

    def __init__(self, namespace: str, publish_clock: bool = True) -> None:
        if not rclpy.ok():
            rclpy.init()
        self.node = Node("experiment_runner", namespace=namespace)
        self.ns = namespace
        self.publish_clock = publish_clock
        self.sim: dict[str, str] = {}
        self.sim_seen = time.monotonic()  # when the arm's diagnostics last came
        self.recorder: dict[str, str] = {}
        self.error = 0.0  # max |e1| over the arm joints, from the controller's status
        self.frozen = FrozenRecorders()
        subscription(self.node, "diagnostics", self._on_diag)
        subscription(self.node, "recorder_status", self._on_rec)
        subscription(self.node, "controller_status", self._on_diag)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == SIM_STATUS:
                self.sim = {kv.key: kv.value for kv in st.values}
                self.sim_seen = time.monotonic()
            elif st.name == CONTROLLER_STATUS:
                values = {kv.key: kv.value for kv in st.values}
                self.error = float(values.get("e1_max_abs_rad", "nan"))

    def _on_rec(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == RECORDER_STATUS:
                self.recorder = {kv.key: kv.value for kv in st.values}
                self.recorder["_message"] = st.message

    def recorded_s(self) -> float:
        """Sim time of the newest state the recorder holds (0 before its first): the loop's progress as the
        recorder sees it, which does not hang on the arm's diagnostics reaching this node."""
        return int(self.recorder.get(STAMP_KEY + full_name("joint_states", self.ns), "0")) * 1e-9

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                break
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.05))

    def spin_until(self, condition: Any, timeout: float, what: str) -> None:
        spin_node_until(self.node, condition, timeout, what, ExperimentError)

    def readers(self, topic: str) -> set[str]:
        return {i.node_name for i in self.node.get_subscriptions_info_by_topic(full_name(topic, self.ns))}

    def subscriptions(self) -> dict[str, list[str]]:
        """Every interface topic's subscriptions, one node name per subscription (a node with two on a
        topic is named twice), this runner's own left out."""
        me = self.node.get_name()
        out = {}
        for t in interface.TOPICS:
            name = full_name(t.name, self.ns)
            out[name] = sorted(i.node_name for i in self.node.get_subscriptions_info_by_topic(name)
                               if i.node_name != me)
        return out

    def has_publisher(self, topic: str) -> bool:
        return bool(self.node.get_publishers_info_by_topic(full_name(topic, self.ns)))

    def matched(self, controller: str = "ehgo", own: bool = False) -> list[str]:
        """What is still unmatched in the graph (empty when ready).

        Every reader the interface names (the controller reads ground_truth instead of joint_states
        as the computed-torque oracle) is subscribed; the trajectory's and the controller's topics
        have their publishers; the recorder has matched every recorded topic that has a publisher,
        so none of their first messages goes unrecorded. `own`: the controller is the user's, of any
        node name; it must read joint_states and publish joint_effort_cmd.
        """
        feed = "ground_truth" if controller == "computed_torque" else "joint_states"
        command = "joint_position_cmd" if controller == "position" else "joint_effort_cmd"
        missing = []
        for t in interface.TOPICS:
            readers = set(t.readers) - {ARM}
            if own or (t.name == "joint_states" and feed != t.name):
                readers.discard(CONTROLLER)
            if t.name == feed and not own:
                readers.add(CONTROLLER)
            have = self.readers(t.name) if readers else set()
            missing += [f"{n} on {t.name}" for n in sorted(readers - have)]
            ours = t.publisher == TRAJECTORY or (t.publisher == CONTROLLER and not own and t.per_step
                                                          and not t.twin_only and t.name != "joint_effort_cmd")
            if (ours or t.name == command) and not self.has_publisher(t.name):
                missing.append(f"{'your controller' if own else t.publisher} publishing {t.name}")
        if own and not self.readers("joint_states") - {TRAJECTORY, RECORDER, ARM, self.node.get_name()}:
            missing.append("your controller on joint_states")
        missing += [f"recorder matched to {t}" for t in recorder_unmatched(self.node, self.recorder)]
        services = {name for name, _types in self.node.get_service_names_and_types()}
        missing += [f"service {s}" for s in ("pause",) if full_name(s, self.ns) not in services]
        return missing

    def recorder_died(self) -> str | None:
        """How and when the recorder died, as the arm's diagnostics say (the sim supervises it), or None."""
        state = self.sim.get("recorder", "")
        return state if state.startswith("died") else None

    def recorder_stopped(self) -> str | None:
        """Why the recorder, still running, stopped recording (a full disk), as it says, or None."""
        return self.recorder.get(STOPPED_KEY)

    def unpause(self) -> None:
        set_paused(self.node, self.spin_until, paused=False, timeout=10.0)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown()


def wait_graph(watcher: GraphWatcher, procs: list[NodeProc], controller: str, timeout: float = 60.0,
               own: bool = False) -> None:
    end = time.monotonic() + timeout
    missing = ["graph"]
    while time.monotonic() < end:
        check_alive(procs)
        watcher.frozen.check(procs, waited_on=True)
        watcher.spin(0.1)
        if (died := watcher.recorder_died()) is not None:
            raise ExperimentError(f"the recorder {died}, before the run began: nothing was recorded")
        missing = watcher.matched(controller, own)
        if not missing:
            return
    raise ExperimentError(f"the graph did not come up within {timeout:g} s; missing: {', '.join(missing)}")


STALL_S = 15.0  # wall seconds in which a running loop must move on by STALL_SIM_S of sim time
STALL_SIM_S = 0.1


def stall_cause(watcher: GraphWatcher, missed_before: int, silent_s: float) -> str:
    """Who holds the loop, from what the arm says (or that it says nothing)."""
    if silent_s > 5.0:
        return (f"the arm's node says nothing (no diagnostics for {silent_s:.0f} s; the recorder's newest state is at "
                f"{watcher.recorded_s():.3f} s)")
    missed = int(watcher.sim.get("missed_commands", "0")) - missed_before
    if missed > 0:
        return f"the controller does not answer ({missed} lockstep periods stepped torque-off without its command)"
    return "the sim waits (for the recorder, or for a command that comes too late)"


def wait_end(watcher: GraphWatcher, procs: list[NodeProc], duration: float, progress: bool, timeout_s: float) -> None:
    """Until sim time reaches `duration`. RunFault when a node dies or freezes, or when the loop stops
    moving: less than STALL_SIM_S of sim time in STALL_S of wall time (a node that hangs without being
    stopped), unless the recorder took new states with no command missed (lockstep held to the pace of a
    starved recorder: slow, not stuck). Sim time is the arm's diagnostics' or, where further on, that of the
    newest state the recorder holds."""
    start = time.monotonic()
    last_print = 0.0
    mark = (start, 0.0, 0)  # wall, sim time and missed commands at the start of the stall window
    moved = (start, 0.0)  # when sim time last moved, and to what
    last_recorded = 0.0  # the newest state the recorder held at the last look
    while True:
        check_alive(procs)
        watcher.spin(0.1)
        recorded = watcher.recorded_s()
        t = max(float(watcher.sim.get("sim_time", 0.0)), recorded)
        now = time.monotonic()
        wall = now - start
        if progress and (now - last_print > 0.25):
            last_print = now
            rtf = t / wall if wall > 0 else 0.0
            late = watcher.sim.get("late_commands", "0")
            sys.stderr.write(f"\r  sim {t:6.2f}/{duration:g} s  real-time x{rtf:5.2f}  "
                             f"|e1| {watcher.error * 1000:7.3f} mrad  late {late}   ")
            sys.stderr.flush()
        if t >= duration - 1e-9:
            if progress:
                sys.stderr.write("\n")
            return
        if (died := watcher.recorder_died()) is not None:  # nothing more would be recorded
            raise RunFault(f"the recorder {died}")
        if t > moved[1]:
            moved = (now, t)
        watcher.frozen.check(procs, waited_on=now - moved[0] >= FROZEN_S, now=now)  # lockstep held for it
        missed = int(watcher.sim.get("missed_commands", "0"))
        if t - mark[1] >= STALL_SIM_S or (recorded > last_recorded and missed == mark[2]):
            mark = (now, t, missed)  # moved on, or stepping at the pace of a slow recorder (no command missed)
        elif now - mark[0] > STALL_S:
            cause = stall_cause(watcher, mark[2], now - watcher.sim_seen)
            raise RunFault(f"the loop stopped moving ({now - mark[0]:.0f} s of wall time for "
                           f"{1000 * (t - mark[1]):.0f} ms of sim time): {cause}")
        last_recorded = max(last_recorded, recorded)
        if wall > timeout_s:
            raise ExperimentError(f"sim time stuck at {t:.3f} s after {wall:.0f} s of wall time")


def wait_first_answer(watcher: GraphWatcher, topic: str, procs: list[NodeProc], timeout: float = 10.0) -> None:
    """Before the clock starts: wait until the recorder holds the controller's answer to the state
    at t = 0 (the sim publishes that state again when it un-pauses; answered both times, the bag
    has one command per state whatever the start-up order). A controller that answers only
    once time runs is not waited for beyond `timeout`."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and int(watcher.recorder.get(full_name(topic, watcher.ns), "0")) < 1:
        check_alive(procs)
        watcher.frozen.check(procs, waited_on=True)
        watcher.spin(0.1)
        if (died := watcher.recorder_died()) is not None:
            raise ExperimentError(f"the recorder {died}, before the run began: nothing was recorded")


def recorder_holds_the_end(sim: dict[str, str], rec: dict[str, str], ns: str, lockstep: bool = False) -> bool:
    """The recorder holds every message the sim says it published, and, of every stamped per-step
    topic it records, the message of the sim's last state (the last state's answer included). In
    lockstep, where every state has its answers, also every state's: each stamped per-step topic holds
    as many distinct stamps as joint_states does (an answer still being repaired by DDS is waited for)."""
    want = {full_name(k[len("published_"):], ns): int(v) for k, v in sim.items() if k.startswith("published_")}
    if not rec or not want or any(int(rec.get(t, 0)) != n for t, n in want.items()):
        return False
    last = round(float(sim.get("sim_time", "0")) * 1e9)
    per_step = {full_name(t.name, ns) for t in interface.TOPICS if t.per_step and t.stamped}
    newest = {k[len(STAMP_KEY):]: int(v) for k, v in rec.items() if k.startswith(STAMP_KEY)}
    if not all(stamp >= last for topic, stamp in newest.items() if topic in per_step):
        return False
    if not lockstep:
        return True
    distinct = {k[len(STAMPS_KEY):]: int(v) for k, v in rec.items() if k.startswith(STAMPS_KEY)}
    states = distinct.get(full_name("joint_states", ns), 0)
    every = {full_name(t.name, ns) for t in interface.TOPICS if t.per_step and t.stamped and t.every_state}
    return all(n >= states for topic, n in distinct.items() if topic in every)


def wait_recorder(watcher: GraphWatcher, procs: list[NodeProc], timeout: float = 20.0, lockstep: bool = False) -> None:
    """Wait until the recorder holds the whole run (recorder_holds_the_end)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            check_alive(procs)
        except RunFault as exc:  # the loop is over: what the recorder holds is what the analysis says
            sys.stderr.write(f"warning: {exc.line('after the run reached its end')}\n")
            return
        watcher.frozen.check(procs, waited_on=True)
        watcher.spin(0.05)
        if recorder_holds_the_end(watcher.sim, watcher.recorder, watcher.ns, lockstep):
            return
        if (died := watcher.recorder_died()) is not None:  # known: no wait for the timeout
            sys.stderr.write(f"warning: the recorder {died}: the recording ends there\n")
            return
        if (stopped := watcher.recorder_stopped()) is not None:
            sys.stderr.write(f"warning: the {stopped}\n")
            return
    sys.stderr.write("warning: the recorder's counts did not reach the sim's before the timeout\n")
