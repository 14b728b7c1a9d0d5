"""A fault holds the arm instead of dropping it: on the real arm's backend over the twin board and on the
twin, the watchdog, the estop, the speed limit, a board read error, the end of the run and close leave every
joint in position mode at its present angle (`fault_action: hold`, the default), or at zero PWM (`limp`,
where an arm under gravity falls). Re-arming returns to PWM with the next effort command, as the start-up
does."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from test_hil_backend import FACTS_WRITE_POSITION, FACTS_WRITE_PWM, PERIOD, SAID, ManualClock, make, period

from qarm_sim.hil import twin_board
from qarm_sim.hil.backend import HILArm
from qarm_sim.hil.safety import SafetyLimits
from qarm_sim.loop import ArmLoop
from qarm_sim.settings import PARAMS, SimSettings, change_problem
from qarm_sim.specs import ARM_JOINTS
from qarm_sim.twin import QArmTwin, TwinConfig

POSE = [0.3, 0.4, 0.5, 0.0]  # the shoulder and the elbow loaded by gravity
# A hold moves a joint by its servo's sag under gravity, no more: the twin's position servo is the XM540's
# default P loop (4.6 duty per rad, qarm_sim.position_mode), which gives 0.02-0.034 rad at loaded poses.
HOLD_RAD = 0.04
FALL_RAD = 0.1  # what an arm left limp under gravity moves at least, in that time
AFTER_S = 2.0
HOLD_U = [0.0, 2.0, 4.0, 0.0]  # roughly gravity's share on the shoulder and elbow at POSE (xi 0.1)


def moved_after(loop: ArmLoop, clock: ManualClock, arm: HILArm, seconds: float = AFTER_S) -> float:
    """The largest excursion of any measured joint from where it was, over `seconds` with no command."""
    start = arm.measure().position.copy()
    most = 0.0
    for _ in range(round(seconds / PERIOD)):
        period(loop, clock)
        most = max(most, float(np.max(np.abs(arm.measure().position - start))))
    return most


def running(fault_action: str, limits: SafetyLimits | None = None) -> tuple[ArmLoop, HILArm, object, ManualClock]:
    loop, arm, card, clock, _ = make(pose=POSE, xi=[0.1] * 4, limits=limits or SafetyLimits(max_duty=1.0),
                                     fault_action=fault_action)
    for _ in range(50):  # driving, in PWM
        period(loop, clock, HOLD_U)
    return loop, arm, card, clock


def estop(loop: ArmLoop, arm: HILArm, clock: ManualClock) -> None:
    loop.estop("estop service")


def watchdog(loop: ArmLoop, arm: HILArm, clock: ManualClock) -> None:
    for _ in range(60):  # 0.12 s of silence: the watchdog (0.1 s) trips
        period(loop, clock)
    assert loop.counters.watchdog_trips == 1


def read_error(loop: ArmLoop, arm: HILArm, clock: ManualClock) -> None:
    board = arm.card.card
    board.read_error_at_s = board.board_time()
    period(loop, clock)
    assert loop.stopped and "injected read error" in loop.stopped and arm.board_errors == 1


def end_of_run(loop: ArmLoop, arm: HILArm, clock: ManualClock) -> None:
    loop.finish()


FAULTS: dict[str, Callable[[ArmLoop, HILArm, ManualClock], None]] = {
    "estop": estop, "watchdog": watchdog, "board read error": read_error, "end of the run": end_of_run}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_a_fault_holds_every_joint_at_its_present_angle_and_limp_lets_it_fall(fault):
    loop, arm, card, clock = running("hold")
    FAULTS[fault](loop, arm, clock)
    assert moved_after(loop, clock, arm) < HOLD_RAD
    options = [a[0] for n, a in card.calls if n == "set_card_specific_options"]
    assert options[-1].startswith("j0_mode=0;j1_mode=0;j2_mode=0;j3_mode=0;")  # every joint to position mode
    loop, arm, card, clock = running("limp")
    FAULTS[fault](loop, arm, clock)
    assert moved_after(loop, clock, arm) > FALL_RAD


def test_the_hold_is_at_the_angle_measured_when_the_fault_came_and_is_said_once():
    loop, arm, card, _clock = running("hold")
    here = arm.measure().position.copy()
    loop.estop("estop service")
    last = card.writes()[-1]
    assert [last[c] for c in FACTS_WRITE_POSITION] == pytest.approx(here.tolist())
    assert [last[c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    loop.estop("again")
    said = [t for lv, t in SAID if lv == "error"]
    assert len(said) == 1 and "estop service" in said[0] and "holding every joint in position mode" in said[0]


def test_a_speed_trip_holds_the_arm_where_it_was_caught():
    loop, arm, _card, clock, _ = make(pose=POSE, xi=[0.1] * 4, limits=SafetyLimits(max_duty=1.0, speed_limit=0.3),
                                     fault_action="hold")
    for _ in range(500):
        period(loop, clock, [40.0, *HOLD_U[1:]])  # the base spun up past 0.3 rad/s
        if loop.stopped:
            break
    assert loop.stopped and "speed limit" in loop.stopped
    assert moved_after(loop, clock, arm) < HOLD_RAD


def test_close_leaves_every_joint_held_and_the_arm_stays_after_the_card_closed():
    for action, bound in (("hold", lambda m: m < HOLD_RAD), ("limp", lambda m: m > FALL_RAD)):
        _loop, arm, card, _clock = running(action)
        arm.close()
        board = card.card
        assert [n for n, _ in card.calls][-1] == "close"
        assert board.modes() == (["position"] * 4 if action == "hold" else ["pwm"] * 4)
        assert bound(max(board.motion_after_close(AFTER_S))), action


def test_re_arming_returns_to_pwm_with_the_next_effort_command_as_the_start_up_does():
    loop, arm, card, clock = running("hold")
    loop.estop("estop service")
    for _ in range(50):
        period(loop, clock, HOLD_U)  # refused while stopped: still held
    assert arm.card.card.modes() == ["position"] * 4
    loop.rearm()
    period(loop, clock)  # re-armed, no command yet: still held
    assert arm.card.card.modes() == ["position"] * 4
    here = arm.measure().position.copy()
    period(loop, clock, HOLD_U)
    assert arm.card.card.modes() == ["pwm"] * 4
    assert [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == pytest.approx([0.1 * u for u in HOLD_U])
    assert np.max(np.abs(arm.measure().position - here)) < 0.005  # no jump at the switch


def test_fault_action_is_checked_by_name():
    assert "fault_action" in (change_problem({"fault_action": "drop"}) or "")
    assert change_problem({"fault_action": "limp"}) is None


def twin_loop(action: str) -> tuple[ArmLoop, QArmTwin, list[float]]:
    """The sim's loop on the twin at POSE, and the u that holds it there against gravity."""
    twin = QArmTwin(TwinConfig(initial_pose=POSE))
    twin.fault_action = action
    hold_u = (twin.gravity_torque(np.asarray(POSE)) / (twin.motors.torque_per_duty * twin.xi)).tolist()
    values = {k: v for k, (v, _d) in PARAMS.items()}
    loop = ArmLoop(twin, SimSettings.from_params({**values, "fault_action": action}), lambda k, t: None,
                   lambda lv, t: None)
    loop.ready = True
    return loop, twin, hold_u


@pytest.mark.parametrize("action", ["hold", "limp"])
def test_the_twin_answers_the_watchdog_and_the_estop_as_the_arm_does(action):
    for fault in ("watchdog", "estop"):
        loop, twin, hold_u = twin_loop(action)
        for _ in range(20):
            loop.effort(loop.time_ns, ARM_JOINTS, hold_u)
            loop.step()
        if fault == "estop":
            loop.estop("estop service")
        while not (loop.counters.watchdog_trips or loop.counters.estops):
            loop.step()
        start, most = twin.q, 0.0
        for _ in range(round(AFTER_S / twin.period_s)):
            loop.step()
            most = max(most, float(np.max(np.abs(twin.q - start))))
        assert loop.counters.watchdog_trips + loop.counters.estops == 1
        assert (most < HOLD_RAD) if action == "hold" else (most > FALL_RAD), (fault, most)
    loop.rearm()
    loop.effort(loop.time_ns, ARM_JOINTS, hold_u)
    assert not twin.holding and twin.torque_enabled  # a valid command takes over again


def test_the_twin_board_can_be_told_to_fail_a_read():
    clock = ManualClock()
    board = twin_board.HIL(clock=clock, sleep=clock.sleep, read_error_at_s=0.01)
    board.open("qarm_usb", "0")
    chans, buf = np.array([1000], dtype=np.int32), np.zeros(1)
    board.read(None, 0, None, 0, None, 0, chans, 1, None, None, None, buf)
    clock.t = 0.02
    with pytest.raises(twin_board.HILError, match="injected read error"):
        board.read(None, 0, None, 0, None, 0, chans, 1, None, None, None, buf)
    board.read(None, 0, None, 0, None, 0, chans, 1, None, None, None, buf)  # once
