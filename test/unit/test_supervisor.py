"""The arm node's dead man, without ROS: the heartbeat's mirror, a twin board restored to a mirrored state,
the hold, and the supervisor process itself: it holds the arm when its node's pipe closes without the
node having said it closed the card, and ends quietly when it did."""

from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import numpy as np
import pytest
from test_hil_backend import FACTS_WRITE_PWM, ManualClock

from qarm_sim.hil import twin_board
from qarm_sim.hil.supervisor import Holder, Mirror, Supervised

POSE = [0.3, 0.4, 0.5, 0.0]


def board_at(clock: ManualClock, pose: list[float] = POSE) -> twin_board.HIL:
    board = twin_board.HIL({"initial_pose": pose}, clock=clock, sleep=clock.sleep, log=[])
    board.open("qarm_usb", "0")
    return board


def test_the_mirror_gives_the_newest_whole_heartbeat(tmp_path):
    node = Mirror(tmp_path / "m", 3, create=True)
    seen = Mirror(tmp_path / "m", 3, create=False)
    assert seen.last() is None
    node.beat(np.array([1.0, 2.0, 3.0]))
    node.beat(np.array([4.0, 5.0, 6.0]))
    t, state = seen.last()  # type: ignore[misc]
    assert state.tolist() == [4.0, 5.0, 6.0] and t > 0
    older = int(np.argmin(node.data[:, 0]))  # the slot the next heartbeat goes to
    node.data[older, 0] += 3.0  # a heartbeat cut in the middle by a SIGKILL: odd, not whole
    node.data[older, 2] = 99.0
    assert seen.last()[1].tolist() == [4.0, 5.0, 6.0]  # type: ignore[index]


def test_a_twin_board_restored_to_a_mirrored_state_is_where_the_dead_node_left_its_arm():
    clock = ManualClock()
    moving = board_at(clock)
    pwm = np.array([*range(11000, 11004)], dtype=np.int32)
    moving.write(None, 0, None, 0, None, 0, pwm, 4, None, None, None, np.array([0.3, 0.0, 0.0, 0.0]))
    moving.set_card_specific_options("j0_mode=1;j1_mode=0;j2_mode=0;j3_mode=0;", 2048)
    clock.t = 0.5
    moving.read(None, 0, None, 0, None, 0, np.array([1000], dtype=np.int32), 1, None, None, None, np.zeros(1))
    fresh = board_at(clock, [0.0] * 4)
    fresh.restore(moving.state())
    assert np.array_equal(fresh.twin.q, moving.twin.q) and np.array_equal(fresh.twin.qd, moving.twin.qd)  # type: ignore[union-attr]
    assert fresh.board_time() == pytest.approx(moving.board_time())


def test_the_hold_is_every_joint_in_position_mode_at_its_angle_and_the_arm_stays():
    clock = ManualClock()
    board = board_at(clock)
    said: list[str] = []
    holder = Holder(board, twin_board.HILError, twin_board.MAX_STRING_LENGTH, "twin", said.append, now=clock)
    last = board.last_writes(1)[0]
    assert board.modes() == ["position"] * 4
    assert [last["values"][last["channels"].index(c)] for c in FACTS_WRITE_PWM] == [0.0] * 4
    assert last["values"][:4] == pytest.approx(POSE, abs=2e-3)
    for _ in range(1100):
        clock.t += 0.002
        holder.tick()
    moved = float(re.search(r"\(max ([0-9.]+)\)", said[-1]).group(1))  # type: ignore[union-attr]
    assert "held for 2.0 s" in said[-1] and moved < 0.04  # the position servo's sag (test_fault_hold)


def _started(tmp_path: Path) -> tuple[Supervised, twin_board.HIL, ManualClock]:
    clock = ManualClock()
    board = board_at(clock)
    sup = Supervised.start("twin", "0", {"params_file": "", "read_error_at_s": 0.0, "log": False},
                           len(board.state()), tmp_path / "supervisor.log", linger_s=3.0)
    return sup, board, clock


def test_the_supervisor_holds_the_arm_when_its_node_s_pipe_closes(tmp_path):
    sup, board, _clock = _started(tmp_path)
    sup.beat(board)
    os.close(sup.fd)  # as a SIGKILL of the node does: the kernel closes its end
    assert sup.proc.wait(60) == 0  # it held, then ended after --linger-s
    text = sup.log.read_text()
    gone = re.search(r"the arm's node is gone \(([0-9.]+) s after its last heartbeat\): every joint held", text)
    assert gone and "held for 2.0 s" in text and "the card closes with every joint held" in text, text
    moved = float(re.search(r"\(max ([0-9.]+)\)", text).group(1))  # type: ignore[union-attr]
    assert moved < 0.04
    assert not sup.mirror.path.exists()


def test_a_node_that_closed_its_card_ends_its_supervisor_quietly(tmp_path):
    sup, board, _clock = _started(tmp_path)
    sup.beat(board)
    sup.closed()
    assert sup.proc.returncode == 0 and not sup.log.exists() and not sup.mirror.path.exists()


def test_a_supervisor_stopped_while_its_node_lives_ends_without_a_hold(tmp_path):
    sup, _board, _clock = _started(tmp_path)
    sup.proc.send_signal(signal.SIGTERM)
    assert sup.proc.wait(30) == 0
    os.close(sup.fd)
