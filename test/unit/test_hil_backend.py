"""The real arm's backend on the twin board, without ROS: the channel map against Quanser's numbers, the
start-up hold, the safety rules (max_duty, limit zones, speed limit, watchdog, estop and re-arm), the
zero PWM on the way out, and the twin board's own HIL API."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from qarm_sim.disturbance import Disturbance
from qarm_sim.hil import twin_board
from qarm_sim.hil.backend import HILArm
from qarm_sim.hil.safety import SafetyLimits, guard, limits_problem
from qarm_sim.hil.settings import PARAMS as HIL_PARAMS
from qarm_sim.hil.settings import discovery_problem, start_problem
from qarm_sim.loop import ArmLoop
from qarm_sim.settings import SimSettings
from qarm_sim.specs import JOINT_UPPER

# Quanser's numbers, typed here from the facts file (not imported from qarm_sim.hil.channels: the test
# is that the package's map agrees with them).
FACTS_WRITE_POSITION = [1000, 1001, 1002, 1003]
FACTS_WRITE_GRIPPER = 1004
FACTS_WRITE_PWM = [11000, 11001, 11002, 11003]
FACTS_WRITE_LED = [11005, 11006, 11007]
FACTS_READ_OTHER = [1000, 1001, 1002, 1003, 1004, 3000, 3001, 3002, 3003, 3004,
                    10000, 10001, 10002, 10003, 10004, 11000, 11001, 11002, 11003, 11004]
FACTS_READ_ANALOG = [5, 6, 7, 8, 9]
PERIOD = 0.002
SAID: list[tuple[str, str]] = []  # what the last rig logged (level, text)


class ManualClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class Recorder:
    """A card that records every call (name, arguments) and passes it to the twin board."""

    def __init__(self, card: Any) -> None:
        self.card = card
        self.calls: list[tuple[str, tuple[Any, ...]]] = []

    def __getattr__(self, name: str) -> Any:
        fn = getattr(self.card, name)

        def call(*args: Any) -> Any:
            self.calls.append((name, tuple(np.array(a, copy=True) if isinstance(a, np.ndarray) else a for a in args)))
            return fn(*args)
        return call

    def writes(self) -> list[dict[int, float]]:
        return [dict(zip(a[6].tolist(), a[11].tolist(), strict=True)) for n, a in self.calls if n == "write"]


def make(modes: list[str] | None = None, limits: SafetyLimits | None = None, pose: list[float] | None = None,
         xi: list[float] | None = None, timeout_s: float = 0.1,
         fault_action: str = "limp") -> tuple[ArmLoop, HILArm, Recorder, ManualClock, list]:
    """The loop on the backend on a recording twin board at a manual clock; the loop's problems."""
    clock = ManualClock()
    board = twin_board.HIL({"initial_pose": pose or [0.0, 0.0, 0.0, 0.0]}, clock=clock, sleep=clock.sleep)
    board.open("qarm_usb", "0")
    card = Recorder(board)
    said = SAID
    said.clear()
    arm = HILArm(card, twin_board.HILError, twin_board.MAX_STRING_LENGTH, "twin", modes or ["pwm"] * 4,
                 xi or [1.0] * 4, Disturbance(), limits or SafetyLimits(max_duty=1.0), 500.0,
                 lambda level, text: said.append((level, text)), now=clock, fault_action=fault_action)
    values = {k: v for k, (v, _d) in HIL_PARAMS.items()}
    settings = SimSettings.from_params({**values, "lockstep_timeout_s": 1.0, "step_count": 1,
                                        "reset_pose": [0.0] * 4, "command_timeout_s": timeout_s,
                                        "fault_action": fault_action})
    problems: list[tuple[str, str]] = []
    loop = ArmLoop(arm, settings, lambda kind, text: problems.append((kind, text)),
                   lambda level, text: said.append((level, text)))
    loop.ready = True
    return loop, arm, card, clock, problems


def period(loop: ArmLoop, clock: ManualClock, u: list[float] | None = None) -> None:
    """One control period: the answer to the latest state (if any), then the next state."""
    if u is not None:
        loop.effort(loop.time_ns, ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"], u)
    clock.t += PERIOD
    loop.step()


def test_every_channel_the_backend_touches_is_quanser_s():
    loop, arm, card, clock, _ = make()
    for _ in range(3):
        period(loop, clock, [0.1, -0.1, 0.05, 0.0])
    loop.set_gripper(1.0)
    loop.set_led([0.0, 1.0, 0.0])
    arm.close()
    names = [n for n, _a in card.calls]
    assert names[:3] == ["set_card_specific_options", "set_double_property", "read"]
    assert names[-1] == "close"
    for name, a in card.calls:
        if name == "read":
            assert a[0].tolist() == FACTS_READ_ANALOG and a[1] == 5
            assert a[2] is None and a[3] == 0 and a[4] is None and a[5] == 0
            assert a[6].tolist() == FACTS_READ_OTHER and a[7] == 20
            assert a[6].dtype == np.int32 and a[8].dtype == np.float64 and a[11].dtype == np.float64
        elif name == "write":
            assert a[0] is None and a[1] == 0 and a[2] is None and a[3] == 0 and a[4] is None and a[5] == 0
            assert a[6].tolist() == [*FACTS_WRITE_POSITION, FACTS_WRITE_GRIPPER, *FACTS_WRITE_PWM, *FACTS_WRITE_LED]
            assert a[7] == 12 and a[6].dtype == np.int32 and a[11].dtype == np.float64
        elif name == "set_double_property":
            assert a[0].tolist() == [128, 129, 130, 131, 133, 134, 135, 136, 138, 139, 140, 141]
            assert a[2].tolist() == [8.89] * 4 + [0.012] * 4 + [10.23] * 4
    options = [a[0] for n, a in card.calls if n == "set_card_specific_options"]
    assert options[0].startswith("j0_mode=0;j1_mode=0;j2_mode=0;j3_mode=0;gripper_mode=0;")  # the hold
    assert options[1].startswith("j0_mode=1;j1_mode=1;j2_mode=1;j3_mode=1;")  # PWM with the first command
    assert "j3_profile_velocity=1.5708;j3_profile_acceleration=1.0472" in options[0]
    last = card.writes()[-1]
    assert [last[c] for c in FACTS_WRITE_PWM] == [0.0] * 4  # the way out: zero PWM
    gripper_led = card.writes()[-2]
    assert gripper_led[FACTS_WRITE_GRIPPER] == pytest.approx(0.9) and [gripper_led[c] for c in FACTS_WRITE_LED] == [
        0.0, 1.0, 0.0]


def test_start_up_holds_the_present_angles_in_position_mode_until_the_first_command():
    pose = [0.3, 0.2, -0.4, 0.1]
    loop, arm, card, clock, _ = make(pose=pose)
    first = card.writes()[0]
    assert [first[c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    held = [first[c] for c in FACTS_WRITE_POSITION]
    assert np.allclose(held, pose, atol=2 * np.pi / 4096)  # the encoder's reading of where it is
    fastest = 0.0
    for _ in range(250):  # half a second without a command: it stays (no jump), and no watchdog trips
        period(loop, clock)
        fastest = max(fastest, float(np.max(np.abs(arm.qd))))
    assert np.allclose(arm.q, pose, atol=0.03)  # the position servo's sag under gravity (P loop), no more
    assert fastest < 0.2
    assert loop.counters.watchdog_trips == 0
    assert [n for n, _ in card.calls].count("set_card_specific_options") == 1
    period(loop, clock, [0.0, 0.0, 0.0, 0.0])
    assert [n for n, _ in card.calls].count("set_card_specific_options") == 2


def test_the_duty_is_xi_u_written_at_once_and_bounded_by_max_duty():
    loop, arm, card, clock, _ = make(xi=[0.1, 0.1, 0.1, 0.1], limits=SafetyLimits(max_duty=0.3))
    period(loop, clock, [1.0, -2.0, 5.0, 0.0])
    loop.effort(loop.time_ns, ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"], [1.0, -2.0, 5.0, -9.0])
    w = card.writes()[-1]  # written on arrival, before the next period
    assert [w[c] for c in FACTS_WRITE_PWM] == pytest.approx([0.1, -0.2, 0.3, -0.3])
    assert arm.safety.max_duty_steps[2] >= 1 and arm.safety.max_duty_steps[3] >= 1
    assert arm.safety.max_duty_steps[0] == 0


def test_duty_that_drives_into_a_limit_zone_is_zeroed_and_duty_out_of_it_passes():
    limits = SafetyLimits(max_duty=1.0, margin_rad=0.05, zone_rad=0.15)
    near = JOINT_UPPER[1] - 0.1  # inside the shoulder's zone
    loop, arm, card, clock, _ = make(pose=[0.0, near, 0.0, 0.0], limits=limits)
    period(loop, clock, [0.0, 0.0, 0.0, 0.0])
    loop.effort(loop.time_ns, ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"], [0.2, 0.2, 0.0, 0.0])
    w = card.writes()[-1]
    assert w[11001] == 0.0 and w[11000] == pytest.approx(0.2)
    assert arm.safety.limit_zone_steps[1] >= 1
    loop.effort(loop.time_ns, ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"], [0.2, -0.2, 0.0, 0.0])
    assert card.writes()[-1][11001] == pytest.approx(-0.2)
    for _ in range(5):
        loop.effort(loop.time_ns, ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"], [0.2, 0.3, 0.0, 0.0])
    assert card.writes()[-1][11001] == 0.0
    assert len([t for _lv, t in SAID if "limit zone" in t]) == 1  # said once, counted every time
    assert arm.safety.limit_zone_steps[1] >= 6


def test_guard_is_the_rule_both_ways_at_both_ends():
    lim = SafetyLimits(max_duty=0.5, margin_rad=0.0, zone_rad=0.1, lower=(-1.0,) * 4, upper=(1.0,) * 4)
    q = np.array([0.95, -0.95, 0.0, 0.95])
    g = guard(lim, np.array([0.4, -0.4, 0.9, -0.2]), q, np.zeros(4))
    assert g.duty.tolist() == [0.0, 0.0, 0.5, -0.2]
    assert g.zoned.tolist() == [True, True, False, False] and g.cut.tolist() == [False, False, True, False]
    assert guard(lim, np.zeros(4), np.zeros(4), np.array([0, 0, 3.0, 0])).too_fast.tolist() == [0, 0, 1, 0]
    assert "max_duty" in (limits_problem(0.0, 1.0, 0.0, 0.0) or "")
    assert "speed_limit" in (limits_problem(0.5, -1.0, 0.0, 0.0) or "")
    with pytest.raises(ValueError, match="max_duty"):
        SafetyLimits(max_duty=1.5)


def test_too_fast_stops_the_arm_until_re_armed():
    loop, arm, card, clock, problems = make(limits=SafetyLimits(max_duty=1.0, speed_limit=0.5))
    names = ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"]
    for _ in range(400):
        period(loop, clock, [8.0, 0.0, 0.0, 0.0])  # full duty on the base: it spins up past 0.5 rad/s
        if loop.stopped:
            break
    assert loop.stopped and "speed limit" in loop.stopped and arm.safety.speed_trips == 1
    assert [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    assert not loop.effort(loop.time_ns, names, [8.0, 0.0, 0.0, 0.0])
    assert problems[-1][0] == "while_stopped" and [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    for _ in range(500):
        period(loop, clock)  # it coasts down, torque off
    assert abs(arm.qd[0]) < 0.5
    loop.rearm()
    period(loop, clock, [0.5, 0.0, 0.0, 0.0])
    assert loop.stopped is None and card.writes()[-1][11000] == pytest.approx(0.5)


def test_estop_zeroes_every_pwm_at_once_and_holds_until_rearm():
    loop, _arm, card, clock, _ = make()
    names = ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"]
    period(loop, clock, [0.2, 0.2, 0.2, 0.2])
    loop.effort(loop.time_ns, names, [0.2, 0.2, 0.2, 0.2])
    n = len(card.writes())
    loop.estop("estop service")
    assert len(card.writes()) == n + 1 and [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    for _ in range(20):
        period(loop, clock, [0.2, 0.2, 0.2, 0.2])
        assert [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    assert loop.counters.estops == 1
    loop.rearm()
    period(loop, clock, [0.2, 0.2, 0.2, 0.2])
    assert [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == pytest.approx([0.2] * 4)


def test_no_command_within_the_timeout_zeroes_the_pwm_and_position_joints_hold():
    loop, _arm, card, clock, _ = make(modes=["pwm", "pwm", "pwm", "position"], pose=[0.0, 0.0, 0.0, 0.5])
    period(loop, clock, [0.3, 0.0, 0.0, 0.0])
    for _ in range(60):  # 0.12 s of silence
        period(loop, clock)
    assert loop.counters.watchdog_trips == 1
    w = card.writes()[-1]
    assert [w[c] for c in FACTS_WRITE_PWM] == [0.0] * 4
    assert w[1003] == pytest.approx(0.5, abs=3e-3)  # the wrist in position mode holds its angle


def test_a_late_tick_is_stamped_with_the_real_time_and_the_skipped_periods_counted():
    loop, arm, card, clock, _ = make()
    for _ in range(10):
        period(loop, clock, [0.1, 0.0, 0.0, 0.0])
    assert loop.time_ns == 10 * 2_000_000 and arm.skipped_periods == 0
    clock.t += 0.02  # the host was busy for 10 periods; the arm moved on
    period(loop, clock, [0.1, 0.0, 0.0, 0.0])
    assert loop.time_ns == 21 * 2_000_000 and arm.skipped_periods == 10
    assert arm.time_ns * 1e-9 == pytest.approx(card.card.board_time(), abs=1e-9)


def test_close_writes_zero_pwm_on_every_joint_before_the_card_closes():
    loop, arm, card, clock, _ = make(fault_action="limp")
    period(loop, clock, [0.5, 0.5, 0.5, 0.5])
    arm.close()
    names = [n for n, _ in card.calls]
    assert names[-2:] == ["write", "close"]
    assert [card.writes()[-1][c] for c in FACTS_WRITE_PWM] == [0.0] * 4


def test_a_board_error_stops_the_arm_and_is_said_in_one_line():
    loop, arm, card, clock, _ = make()
    period(loop, clock, [0.1, 0.0, 0.0, 0.0])

    def broken(*_a: Any) -> None:
        raise twin_board.HILError("USB device removed\nsecond line")

    card.card.read = broken
    period(loop, clock)
    assert loop.stopped == "board error: USB device removed" and arm.board_errors == 1


def test_the_node_is_safe_by_default_about_who_may_command_it():
    assert discovery_problem({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, False) is None
    assert "SUBNET" in (discovery_problem({}, False) or "")
    assert "SUBNET" in (discovery_problem({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, False) or "")
    assert "ROS_STATIC_PEERS" in (discovery_problem({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                                                     "ROS_STATIC_PEERS": "10.0.0.2"}, False) or "")
    assert discovery_problem({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, True) is None
    values = {k: v for k, (v, _d) in HIL_PARAMS.items()}
    local = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert start_problem(values, local) is None
    assert "wall" in (start_problem({**values, "clock_mode": "lockstep"}, local) or "")
    assert "paused" in (start_problem({**values, "start_paused": True}, local) or "")
    assert "max_duty" in (start_problem({**values, "max_duty": 2.0}, local) or "")
    assert "board" in (start_problem({**values, "board": "q8_usb"}, local) or "")


def test_the_twin_board_speaks_quanser_s_api():
    clock = ManualClock()
    card = twin_board.HIL(clock=clock, sleep=clock.sleep)
    with pytest.raises(twin_board.HILError, match="not open"):
        card.read(None, 0, None, 0, None, 0, np.array([1000], dtype=np.int32), 1, None, None, None, np.zeros(1))
    with pytest.raises(twin_board.HILError):
        card.open("q8_usb", "0")
    card.open("qarm_usb", "0")
    assert card.is_valid()
    card.set_card_specific_options("j0_mode=1;j1_mode=0;j2_mode=0;j3_mode=0;", twin_board.MAX_STRING_LENGTH)
    with pytest.raises(twin_board.HILError, match="cannot be written"):
        card.write(None, 0, None, 0, None, 0, np.array([1234], dtype=np.int32), 1, None, None, None, np.zeros(1))
    card.write(None, 0, None, 0, None, 0, np.array([11000], dtype=np.int32), 1, None, None, None, np.array([0.5]))
    task = card.task_create_reader(500, np.array([5], dtype=np.int32), 1, None, 0, None, 0,
                                   np.array([1000, 3000], dtype=np.int32), 2)
    card.task_set_buffer_overflow_mode(task, twin_board.BufferOverflowMode.OVERWRITE_ON_OVERFLOW)
    card.task_start(task, twin_board.Clock.HARDWARE_CLOCK_0, 500.0, 2**32 - 1)
    other, analog = np.zeros(2), np.zeros(1)
    for _ in range(250):  # half a second of board time, paced by the task
        card.task_read(task, 1, analog, None, None, other)
    assert clock.t == pytest.approx(0.5) and card.board_time() == pytest.approx(0.5)
    assert other[0] > 0.05 and other[1] > 0.0 and analog[0] > 0.0  # the base turns under +duty
    card.task_stop(task)
    card.task_delete(task)
    card.close()
    assert not card.is_valid()


def test_a_script_written_for_quanser_s_api_runs_on_the_twin_board_by_changing_its_imports(tmp_path):
    """docs/examples/hil_duty_step.py, with its quanser.hardware imports replaced by the twin board's one line."""
    from conftest import REPO

    text = (REPO / "docs" / "examples" / "hil_duty_step.py").read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("from quanser.hardware")]
    assert len(lines) == 2
    swapped = text.replace(lines[0], "from qarm_sim.hil.twin_board import HIL, HILError, MAX_STRING_LENGTH, Clock, "
                                     "BufferOverflowMode").replace(lines[1], "")
    namespace: dict[str, Any] = {"__name__": "example"}
    exec(compile(swapped, "hil_duty_step.py", "exec"), namespace)
    rows = namespace["main"](0.3, 0.2)
    assert len(rows) == 100
    assert rows[-1][1] > rows[0][1] and rows[-1][2] > 0.0  # the base turns the positive way, paced at 500 Hz
