"""The arm's loop and its clock without ROS: a twin, fake timers and a fake wall clock."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import pytest

from qarm_sim.loop import ArmLoop
from qarm_sim.node.clock import SimClock
from qarm_sim.settings import PARAMS, SimSettings
from qarm_sim.specs import ARM_JOINTS
from qarm_sim.twin import QArmTwin, TwinConfig


class FakeTimer:
    def __init__(self, period: float) -> None:
        self.period, self.resets, self.cancelled = period, 0, False

    def reset(self) -> None:
        self.resets += 1

    def cancel(self) -> None:
        self.cancelled = True


class Problems:
    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def __call__(self, kind: str, message: str) -> None:
        self.counts[kind] += 1


def make(now: list[float] | None = None, waiting=lambda: None, **values):
    p = {name: default for name, (default, _desc) in PARAMS.items()}
    p.update(values)
    settings = SimSettings.from_params(p)
    loop = ArmLoop(QArmTwin(TwinConfig.from_params(p)), settings, Problems(), lambda _level, _text: None)
    timers: list[FakeTimer] = []
    published: list[bool] = []

    def timer(period: float, _cb: object) -> FakeTimer:
        timers.append(FakeTimer(period))
        return timers[-1]

    clock = SimClock(loop, published.append, lambda: None, waiting, lambda: 0, lambda: False, timer,
                     lambda _level, _text: None, now=(lambda: now[0]) if now is not None else time.monotonic)
    loop.ready = True
    return loop, clock, timers, published


def answer(loop: ArmLoop) -> None:
    assert not loop.effort(loop.time_ns, ARM_JOINTS, [0.0] * 4)  # on the wall clock nothing steps on it


def test_a_wall_tick_without_the_answer_to_the_latest_state_counts_a_late_command():
    loop, clock, _timers, _published = make(clock_mode="wall", command_timeout_s=10.0)
    clock.wall_tick()  # no controller yet: not late, counted apart
    assert clock.counters.ticks_before_first_command == 1 and clock.counters.late_commands == 0
    answer(loop)
    clock.wall_tick()  # answered in time
    assert clock.counters.late_commands == 0
    clock.wall_tick()  # the answer to the state of the last tick never came
    assert clock.counters.late_commands == 1 and loop.counters.steps == 3


def test_a_command_waiting_in_the_queue_at_the_tick_is_in_time():
    """rclpy runs a ready timer before a ready subscription: the tick takes what already came."""
    box: list[ArmLoop] = []
    loop, clock, _timers, _published = make(clock_mode="wall", waiting=lambda: answer(box[0]))
    box.append(loop)
    loop.got_first_command = True
    clock.wall_tick()
    assert clock.counters.late_commands == 0 and loop.counters.commands == 1


def test_a_late_wall_tick_restarts_the_period_instead_of_catching_up():
    now = [1000.0]
    _loop, clock, timers, _published = make(now, clock_mode="wall")
    (timer,) = timers
    assert timer.period == pytest.approx(1.0 / 500.0)
    clock.wall_tick()  # the first tick: nothing to compare with
    before = clock.counters.overrun_ticks
    now[0] += 1.2 * clock.tick_period  # on time, give or take
    clock.wall_tick()
    assert timer.resets == 0 and clock.counters.overrun_ticks == before
    now[0] += 10 * clock.tick_period  # the sim was not scheduled for 10 periods
    clock.wall_tick()
    assert timer.resets == 1 and clock.counters.overrun_ticks == before + 1


def test_lockstep_steps_on_the_answer_to_the_latest_state_only():
    loop, clock, _timers, published = make(clock_mode="lockstep")
    assert loop.effort(0, ARM_JOINTS, [0.1] * 4)  # answers the state at t = 0: the clock steps
    clock.advance()
    assert loop.time_ns == 2_000_000 and published == [False]
    assert not loop.effort(0, ARM_JOINTS, [0.1] * 4) and loop.problems.counts["stale_command"] == 1


def test_an_answer_that_came_while_paused_steps_on_resume_and_the_state_is_not_sent_twice():
    now = [0.0]
    loop, clock, _timers, published = make(now, clock_mode="lockstep", start_paused=True)
    clock.started()
    now[0] += 0.5  # paused, unanswered: the state goes out again (the loop may have matched since)
    clock.lockstep_watch()
    assert published == [True] and loop.time_ns == 0
    assert loop.effort(0, ARM_JOINTS, [0.0] * 4)
    clock.advance()  # paused: no step
    assert loop.time_ns == 0
    loop.paused = False
    clock.resumed()
    assert loop.time_ns == 2_000_000 and published == [True, False]


def test_lockstep_waits_for_a_slow_recorder_and_says_how_often():
    loop, clock, _timers, _published = make(clock_mode="lockstep")
    backlog = [200]
    clock.backlog = lambda: backlog[0]
    assert loop.effort(0, ARM_JOINTS, [0.0] * 4)
    clock.advance()
    assert loop.time_ns == 0 and clock.counters.recorder_holds == 1
    backlog[0] = 10
    clock.on_recorder_progress()
    assert loop.time_ns == 2_000_000


def test_the_watchdog_zeroes_the_pwm_joints_once_and_a_valid_command_turns_them_on():
    loop, _clock, _timers, _published = make(clock_mode="wall", command_timeout_s=0.01)
    answer(loop)
    for _ in range(20):
        loop.step()
    assert loop.counters.watchdog_trips == 1 and not loop.backend.torque_enabled
    assert loop.counters.torque_off_steps >= 14
    assert loop.effort(loop.time_ns, ARM_JOINTS, [0.5] * 4) is False and loop.backend.torque_enabled
    assert np.all(loop.backend.u == 0.5)
