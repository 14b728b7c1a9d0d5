"""The controller node's rules, without ROS: when a sample waits for its reference, what it is computed
with, the silence of joint_states, and changed gains applied by each controller itself."""

from __future__ import annotations

import numpy as np
import pytest

from ehgo_control.control.baselines import PidController, default_pid_values, pid_gains_from
from ehgo_control.control.computed_torque import ComputedTorque
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.gain_files import controller_values
from ehgo_control.control.gains import GainError, gains_from
from ehgo_control.control.reference_buffer import Window
from ehgo_control.control.reference_gate import WALL_WAIT_S, ReferenceGate
from ehgo_control.nodes.controller_io import StatesWatch
from qarm_sim.twin import QArmTwin

Y = np.array([0.1, 0.2, -0.3, 0.0])


def window(stamp_ns: int, points: int = 10, value: float = 0.5) -> Window:
    offsets = np.arange(points, dtype=np.int64) * 2_000_000
    pos = np.full((points, 4), value)
    return Window(stamp_ns, offsets, pos, np.full((points, 4), 0.1), np.full((points, 4), 0.01))


def gate(**kw) -> tuple[ReferenceGate, list[tuple[str, str]]]:
    said: list[tuple[str, str]] = []
    return ReferenceGate(lambda level, text: said.append((level, text)), **kw), said


def test_a_covered_sample_is_computed_at_once_with_its_window_s_point():
    g, _said = gate()
    g.add(window(0))
    assert g.sample(4_000_000, Y, now=0.0)[0] == 4_000_000
    ref = g.reference_for(4_000_000, Y)
    assert np.all(ref.position == 0.5) and np.all(ref.velocity == 0.1)


def test_in_lockstep_a_sample_waits_for_its_reference_however_long():
    g, said = gate()
    g.learn_clock("lockstep")
    assert g.sample(0, Y, now=0.0) is None
    assert g.check(now=100.0) is None  # time stands still: nothing is lost by waiting
    assert g.add(window(0))[0] == 0
    assert ("info", "the sim runs in lockstep: each sample waits for its reference") in said


def test_a_waiting_sample_keeps_its_speed_reading_and_the_newest_sample_replaces_it():
    g, _said = gate()
    g.learn_clock("lockstep")
    assert g.sample(0, Y, now=0.0, speed=Y + 0.5) is None
    assert g.sample(2_000_000, Y + 1.0, now=0.0, speed=Y + 2.0) is None  # the newest waits
    stamp, y, speed = g.add(window(0))
    assert stamp == 2_000_000 and np.array_equal(y, Y + 1.0) and np.array_equal(speed, Y + 2.0)
    assert g.sample(4_000_000, Y, now=0.0, speed=Y - 1.0).speed is not None  # covered: at once, with it


def test_on_the_wall_clock_a_sample_waits_at_most_a_few_periods():
    g, _said = gate(wait_for_reference=True)
    g.learn_clock("wall")
    g.add(window(0))
    assert g.sample(100_000_000, Y, now=10.0) is None  # past the window: it waits
    assert g.check(now=10.0 + WALL_WAIT_S / 2) is None
    assert g.check(now=10.0 + 2 * WALL_WAIT_S)[0] == 100_000_000


def test_with_no_arm_and_no_reference_it_holds_the_present_pose_and_stops_waiting():
    g, said = gate(reference_wait_s=0.5)
    assert g.sample(0, Y, now=0.0) is None  # the clock is not known yet: wait like lockstep
    assert g.check(now=0.4) is None
    assert g.check(now=0.6)[0] == 0
    assert g.clock_mode == "wall" and g.wait_disabled
    assert ("warning", "no reference arrived: holding the present pose until one does") in said
    held = g.reference_for(0, Y)
    assert np.array_equal(held.position, Y) and not held.velocity.any()
    stamp, y, speed = g.sample(2_000_000, Y + 1.0, now=0.7)  # no more waiting
    assert stamp == 2_000_000 and np.array_equal(y, Y + 1.0) and speed is None
    assert np.array_equal(g.reference_for(2_000_000, Y + 1.0).position, Y)  # the first pose, held
    assert g.samples_before_first_reference == 2


def test_a_silent_trajectory_s_last_point_is_held_with_zero_velocity_until_it_is_back():
    g, said = gate()
    g.learn_clock("wall")
    g.add(window(0, value=0.7))
    late = g.reference_for(1_000_000_000, Y)
    assert g.stale_reference and np.all(late.position == 0.7) and not late.velocity.any()
    assert g.sample(1_002_000_000, Y, now=0.0)[0] == 1_002_000_000  # stale: no waiting
    g.add(window(1_004_000_000))
    g.reference_for(1_004_000_000, Y)
    assert not g.stale_reference and ("info", "the reference is back") in said


def test_a_reset_holds_the_new_pose():
    g, _said = gate()
    g.reference_for(0, Y)
    g.restarted(Y + 0.2)
    assert np.array_equal(g.reference_for(0, Y).position, Y + 0.2)


def test_the_states_watch_says_warn_then_error_once_each_and_when_they_are_back():
    w = StatesWatch()
    assert w.check(10.0) is None  # nothing seen yet: nothing to miss
    assert w.seen(0.0) is None
    assert w.check(0.5) is None
    assert w.check(1.5)[0] == 1 and w.check(2.0) is None
    assert w.check(6.0)[0] == 2 and w.check(9.0) is None
    assert w.seen(9.5) == "joint_states are back after 9.5 s" and w.level == 0


def test_each_controller_applies_its_changed_gains_itself_and_refuses_bad_ones():
    values = controller_values("tuned")
    ehgo = EhgoController(gains_from(values), hold="foh")
    new = {**values, "arm_joint.epsilon": 0.01}
    ehgo.update_gains(new, ["arm_joint.epsilon"])
    assert ehgo.gains[2].epsilon == 0.01 and ehgo.gains[1].epsilon == values["shoulder_joint.epsilon"]
    with pytest.raises(GainError, match=r"arm_joint\.gamma2"):
        ehgo.update_gains({**values, "arm_joint.gamma2": 0.1}, ["arm_joint.gamma2"])
    pid = PidController(pid_gains_from(values))
    pid.update_gains({**values, "base_joint.pid_kp": 2000.0}, ["base_joint.pid_kp"])
    assert pid.gains[0].kp == 2000.0 and pid.gains[1].kp == default_pid_values()["shoulder_joint.pid_kp"]
    oracle = ComputedTorque(QArmTwin(), gains_from(values), [0.085, 0.065, 0.075, 0.1])
    oracle.update_gains({**values, "base_joint.alpha1": 12.0}, ["base_joint.alpha1"])
    assert oracle.gains[0].alpha1 == 12.0
