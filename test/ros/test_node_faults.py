"""Nodes that die, in one executor: the dead node is removed and destroyed, as SIGKILL leaves it;
the others carry on as documented (the watchdog, the silence, the held reference)."""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node

from ehgo_control.control.types import Reference
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from ehgo_control.testing.harness import Samples, controller_node, params
from qarm_sim import kinematics
from qarm_sim.node.sim_node import QArmSimNode


def _loop(ros, clock="wall"):
    samples = ros.add(Samples())
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode=clock)))
    ctl = ros.add(controller_node("ehgo", "tuned", {}))
    traj = ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory")))
    ros.wait_matched(sim.outbox.pubs["joint_states"], 3)
    return samples, sim, ctl, traj


def _kill(ros, node):
    ros.executor.remove_node(node)
    ros.nodes.remove(node)
    node.destroy_node()


def _tool_error(samples, after_ns):
    truth, ref = samples.series["ground_truth"], samples.series["reference"]
    errs = [float(np.linalg.norm(kinematics.forward(np.array(truth[s].points[0].positions))
                                 - kinematics.forward(np.array(ref[s].points[0].positions))))
            for s in sorted(truth) if s >= after_ns and s in ref]
    return max(errs), len(errs)


def test_a_killed_controller_trips_the_watchdog_once_and_a_new_one_resumes_tracking(qarm_ros):
    samples, sim, ctl, _traj = _loop(qarm_ros)
    qarm_ros.spin_until(lambda: sim.twin.time >= 3.0, 60, "3 s of tracking")
    _kill(qarm_ros, ctl)
    qarm_ros.spin_until(lambda: sim.loop.counters.watchdog_trips >= 1, 30, "the watchdog")
    killed_at, killed_at_ns = sim.twin.time, sim.twin.time_ns
    qarm_ros.spin_until(lambda: sim.twin.time >= killed_at + 0.5, 30, "half a second without a controller")
    assert sim.loop.counters.watchdog_trips == 1 and not sim.twin.torque_enabled
    assert sim.loop.torque_off_reported  # said, once (the flag keeps it from being said again)
    off = sim.loop.counters.torque_off_steps
    assert 250 <= off <= sim.loop.counters.steps - 1500  # half a second at least, none of the 3 s before
    qarm_ros.add(controller_node("ehgo", "tuned", {}))
    first = [None]

    def commanded() -> bool:
        cmds = [s for s in samples.series.get("joint_effort_cmd", {}) if s > sim.twin.time_ns - 10**8]
        if cmds and first[0] is None:
            first[0] = min(cmds)
        return first[0] is not None

    qarm_ros.spin_until(commanded, 30, "the new controller's first command")
    qarm_ros.spin_until(lambda: sim.twin.time_ns >= first[0] + 4 * 10**9, 60, "4 s of the new controller")
    err, n = _tool_error(samples, first[0] + 3 * 10**9)
    assert n > 100 and err < 0.005
    assert sim.loop.counters.watchdog_trips == 1
    back_on = (first[0] - killed_at_ns) // 2_000_000  # steps from the trip to the new controller's first command
    assert sim.loop.counters.torque_off_steps <= back_on + 2  # counting stopped when the torque came back


def test_a_killed_sim_is_noticed_once_and_a_new_sim_is_followed(qarm_ros):
    _samples, sim, ctl, _traj = _loop(qarm_ros)
    levels = []
    watcher = qarm_ros.add(Node("status_watcher", namespace="qarm"))
    watcher.create_subscription(DiagnosticArray, "controller_status",
                                lambda m: levels.extend(st.level for st in m.status), 100)
    qarm_ros.spin_until(lambda: sim.twin.time >= 1.0, 60, "1 s of the loop")
    at_kill = len(levels)
    _kill(qarm_ros, sim)
    qarm_ros.spin_until(lambda: DiagnosticStatus.ERROR in levels[at_kill:], 30, "the controller to say ERROR")
    t = time.monotonic()
    qarm_ros.spin_until(lambda: time.monotonic() > t + 1.0, 5, "a second more of silence")
    said = [b for b in levels[at_kill:] if b in (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)]
    # a busy machine may starve the wall-clock sim before the kill: that silence's WARN was said then
    starved = at_kill > 0 and levels[at_kill - 1] == DiagnosticStatus.WARN
    assert said == ([DiagnosticStatus.ERROR] if starved else [DiagnosticStatus.WARN, DiagnosticStatus.ERROR])
    samples_before = ctl.samples
    new = qarm_ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall")))
    # 500 answers to the new sim, however many of its wall-clock states a busy machine lets through
    qarm_ros.spin_until(lambda: ctl.samples > samples_before + 500 and new.loop.counters.commands > 500, 120,
                        "500 samples of the new sim, and their commands back")
    assert ctl.watch.level == 0


def test_a_killed_trajectory_leaves_the_controller_holding_its_last_point(qarm_ros):
    samples, sim, ctl, traj = _loop(qarm_ros, clock="wall")
    qarm_ros.spin_until(lambda: sim.twin.time >= 3.0, 60, "3 s of the loop")
    _kill(qarm_ros, traj)
    qarm_ros.spin_until(lambda: ctl.gate.stale_reference, 30, "the controller to notice")
    held = ctl.gate.refs.latest()
    assert isinstance(held, Reference) and not held.velocity.any() and not held.acceleration.any()
    t = sim.twin.time
    qarm_ros.spin_until(lambda: sim.twin.time >= t + 2.0, 60, "2 s of holding")
    truth = samples.series["ground_truth"]
    last = truth[max(truth)].points[0].positions
    np.testing.assert_allclose(last[:3], held.position[:3], atol=0.01)  # it went to the held point and stays
    assert sim.loop.counters.watchdog_trips == 0
