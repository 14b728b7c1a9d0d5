"""Fuzzed input (hypothesis): every command check and every file loader refuses bad input with a
one-line reason that names it, never a traceback (the sim's side: ros/test_fuzz_sim.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ehgo_control import scenarios
from ehgo_control.control.gain_files import file_values
from ehgo_control.control.gains import GainError
from ehgo_control.experiment.studies import monte_carlo, tuning
from qarm_sim.specs import ARM_JOINTS, N_ARM
from qarm_sim.validation import (
    GRIPPER_CLOSED_RAD,
    CommandRejected,
    disturbance_update,
    effort_command,
    gripper_goal,
    led_rgb,
    position_command,
)

FLOATS = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([1e308, -1e308, 0.0, 1.0])
NAMES = st.lists(st.sampled_from([*ARM_JOINTS, "gripper", "", "base_joint "]) | st.text(max_size=12), max_size=6)
QUICK = settings(max_examples=300, deadline=None)


def _one_line(exc: Exception, *names: str) -> None:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text
    assert any(n in text for n in names), text


@QUICK
@given(names=NAMES, efforts=st.lists(FLOATS, max_size=6), pwm=st.lists(st.booleans(), min_size=N_ARM, max_size=N_ARM))
def test_effort_commands(names, efforts, pwm):
    try:
        u = effort_command(names, efforts, np.array(pwm))
    except CommandRejected as exc:
        _one_line(exc, "joint_effort_cmd")
        return
    assert u.shape == (N_ARM,) and np.isfinite(u).all()
    assert set(names) <= set(ARM_JOINTS)


@QUICK
@given(data=st.lists(FLOATS, max_size=7))
def test_position_commands_are_clipped_or_refused(data):
    try:
        goal, _clipped = position_command(data)
    except CommandRejected as exc:
        _one_line(exc, "joint_position_cmd")
        return
    assert len(data) == N_ARM and np.isfinite(goal).all()


@QUICK
@given(value=FLOATS, rgb=st.lists(FLOATS, max_size=5))
def test_gripper_and_led(value, rgb):
    try:
        assert 0.0 <= gripper_goal(value) <= GRIPPER_CLOSED_RAD
    except CommandRejected as exc:
        _one_line(exc, "gripper_cmd")
        assert not math.isfinite(value)
    try:
        assert all(0.0 <= v <= 1.0 for v in led_rgb(rgb))
    except CommandRejected as exc:
        _one_line(exc, "led_cmd")


@QUICK
@given(names=NAMES, amp=st.lists(FLOATS, max_size=5), freq=st.lists(FLOATS, max_size=5),
       phase=st.lists(FLOATS, max_size=5))
def test_disturbance_commands(names, amp, freq, phase):
    current = {"disturbance_amplitude": [0.0] * 4, "disturbance_frequency": [0.75] * 4,
               "disturbance_phase": [0.0] * 4, "disturbance_enabled": [False] * 4}
    try:
        new = disturbance_update(current, names, amp, freq, phase)
    except CommandRejected as exc:
        _one_line(exc, "disturbance_cmd")
        return
    assert all(len(v) == N_ARM for v in new.values())


YAML_VALUES = st.recursive(
    st.none() | st.booleans() | FLOATS | st.integers() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4),
    max_leaves=12)
KEYS = {
    "scenario": [*sorted(scenarios.KEYS), "sim", "claims", "nonsense"],
    "robustness": [*sorted(monte_carlo.FILE_KEYS), "draw", "nonsense"],
    "training": [*sorted(tuning.TRAIN_KEYS), "nonsense"],
}


def _doc(keys: list[str]) -> st.SearchStrategy[object]:
    return st.dictionaries(st.sampled_from(keys), YAML_VALUES, max_size=5) | YAML_VALUES


LOADERS = {
    "scenario": (scenarios.load, scenarios.ScenarioError),
    "robustness": (monte_carlo.load, monte_carlo.DistributionError),
    "training": (tuning.load_training, tuning.TrainingError),
}


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_file_loaders_refuse_what_they_cannot_use_in_one_line_naming_the_file(kind, tmp_path_factory):
    folder = tmp_path_factory.mktemp(kind)
    load, error = LOADERS[kind]

    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(doc=_doc(KEYS[kind]))
    def check(doc):
        path = folder / "fuzz.yaml"
        try:
            path.write_text(yaml.safe_dump(doc))
        except (ValueError, OverflowError):
            return
        try:
            load(path)
        except error as exc:
            _one_line(exc, str(path))

    check()


@settings(max_examples=150, deadline=None)
@given(text=st.text(max_size=200))
def test_a_params_file_of_any_text_is_read_or_refused_in_one_line(text, tmp_path_factory):
    path = Path(tmp_path_factory.mktemp("params")) / "p.yaml"
    path.write_text(text)
    try:
        file_values(path)
    except GainError as exc:
        _one_line(exc, str(path))


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_key_with_a_newline_is_named_on_one_line(kind, tmp_path):
    """Found by the fuzzing above: a key "\\n" under draw made a two-line error."""
    load, error = LOADERS[kind]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"draw": {"\n": None}} if kind == "robustness" else {"\n": [1, 2, 3]}))
    with pytest.raises(error) as info:
        load(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)
