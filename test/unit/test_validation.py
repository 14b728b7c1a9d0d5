"""The sim's input checks, without ROS: what a command means, or the counter and reason that refuse it."""

import math

import numpy as np
import pytest

from qarm_ros.files import replace_text, yaml_mapping
from qarm_sim.validation import (
    CommandRejected,
    Watchdog,
    disturbance_update,
    effort_command,
    gripper_goal,
    led_rgb,
    position_command,
)

NAMES = ["base_joint", "shoulder_joint", "arm_joint", "wrist_joint"]
PWM = np.array([True, True, True, True])


def kind_of(fn, *args):
    with pytest.raises(CommandRejected) as info:
        fn(*args)
    assert "\n" not in str(info.value)
    return info.value.kind


def test_effort_commands_by_name_in_any_order():
    u = effort_command(list(reversed(NAMES)), [4.0, 3.0, 2.0, 1.0], PWM)
    assert u.tolist() == [1.0, 2.0, 3.0, 4.0]
    # A joint in position mode needs no value and gets u = 0.
    u = effort_command(NAMES[:3], [1.0, 2.0, 3.0], np.array([True, True, True, False]))
    assert u.tolist() == [1.0, 2.0, 3.0, 0.0]


def test_bad_effort_commands_are_filed_by_kind():
    assert kind_of(effort_command, NAMES, [1.0, 2.0], PWM) == "bad_length"
    assert kind_of(effort_command, NAMES, [1.0, math.nan, 0.0, 0.0], PWM) == "not_finite"
    assert kind_of(effort_command, NAMES, [1.0, math.inf, 0.0, 0.0], PWM) == "not_finite"
    assert kind_of(effort_command, [*NAMES[:3], "elbow"], [0.0] * 4, PWM) == "unknown_joint"
    assert kind_of(effort_command, NAMES[:3], [0.0] * 3, PWM) == "missing_joint"


def test_position_gripper_and_led_commands():
    goal, clipped = position_command([0.0, 0.1, -0.1, 0.0])
    assert goal.tolist() == [0.0, 0.1, -0.1, 0.0] and not clipped
    goal, clipped = position_command([10.0, 0.0, 0.0, 0.0])
    assert clipped and goal[0] < 10.0
    assert kind_of(position_command, [0.0] * 3) == "bad_position_cmd"
    assert gripper_goal(2.0) == gripper_goal(1.0) > gripper_goal(0.5) > gripper_goal(-1.0) == 0.0
    assert kind_of(gripper_goal, math.nan) == "bad_gripper_cmd"
    assert led_rgb([2.0, 0.5, -1.0]) == [1.0, 0.5, 0.0]
    assert kind_of(led_rgb, [0.0, 0.0]) == "bad_led_cmd"


def test_a_disturbance_command_sets_and_enables_only_the_named_joints():
    current = {"disturbance_amplitude": [0.0] * 4, "disturbance_frequency": [0.75] * 4,
               "disturbance_phase": [0.0] * 4, "disturbance_enabled": [False] * 4}
    new = disturbance_update(current, ["arm_joint"], [2.0], [1.5], [])
    assert new["disturbance_amplitude"] == [0.0, 0.0, 2.0, 0.0]
    assert new["disturbance_frequency"] == [0.75, 0.75, 1.5, 0.75]
    assert new["disturbance_phase"] == [0.0] * 4
    assert new["disturbance_enabled"] == [False, False, True, False]
    assert current["disturbance_amplitude"] == [0.0] * 4  # the input is not changed
    assert kind_of(disturbance_update, current, ["nope"], [1.0], [1.0], [1.0]) == "unknown_joint"


def test_the_watchdog_expires_after_its_timeout_of_sim_time():
    dog = Watchdog()
    dog.fed(1_000)
    assert not dog.expired(1_000 + 100, 100)
    assert dog.expired(1_000 + 101, 100)


def test_every_config_file_reader_says_which_file_and_why_in_one_line(tmp_path):
    class Bad(ValueError):
        pass

    empty, listed, broken = tmp_path / "empty.yaml", tmp_path / "list.yaml", tmp_path / "broken.yaml"
    empty.write_text("")
    listed.write_text("- 1\n- 2\n")
    broken.write_text("a: [1, 2\n")
    assert yaml_mapping(empty, Bad, "x") == {}
    for path, reason in ((tmp_path / "missing.yaml", "cannot be read"), (broken, "not valid YAML"),
                         (listed, "expected a mapping of scenario keys")):
        with pytest.raises(Bad) as err:
            yaml_mapping(path, Bad, "scenario keys")
        assert str(path) in str(err.value) and reason in str(err.value) and "\n" not in str(err.value)


def test_a_file_replaced_whole_keeps_what_was_there_when_the_disk_is_full(tmp_path, monkeypatch):
    import errno
    import os

    path = tmp_path / "metrics.json"
    replace_text(path, "first")
    replace_text(path, "second")
    assert path.read_text() == "second" and sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]

    def full(src: object, dst: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(OSError, match="No space"):
        replace_text(path, "third")
    assert path.read_text() == "second" and sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]
