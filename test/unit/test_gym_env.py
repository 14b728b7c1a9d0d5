"""The Gymnasium environment (qarm_ehgo/QArmTrack-v0) and the policy adapter, without ROS."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import REPO
from gymnasium.utils.env_checker import check_env

from ehgo_control.control.batch import run_batch
from ehgo_control.control.controllers import load_factory
from ehgo_control.experiment import gym_env
from ehgo_control.experiment.studies import monte_carlo as mc
from qarm_sim.kinematics import forward
from qarm_sim.twin import QArmTwin, TwinConfig

EXAMPLE = REPO / "docs" / "examples" / "pd_gravity"


def test_it_passes_gymnasium_s_checker_and_is_made_by_its_id():
    env = gym.make(gym_env.ENV_ID, duration_s=0.2)
    check_env(env.unwrapped, skip_render_check=True)
    other = gym.make(f"ehgo_control.experiment.gym_env:{gym_env.ENV_ID}", ground_truth=True, horizon=3,
                     duration_s=0.1)
    obs, _info = other.reset(seed=1)
    assert obs["reference"].shape == (3, 3, 4) and {"q", "qd", "y"} <= set(obs)


def test_a_seed_gives_the_same_episode_and_robustness_twin_i_is_scripts_robustness_s():
    path = REPO / "config" / "robustness" / "default.yaml"
    env = gym_env.QArmTrackEnv(robustness=str(path), duration_s=0.1, ground_truth=True)
    a, info_a = env.reset(seed=7)
    rewards_a = [env.step(np.full(4, 0.5))[1] for _ in range(20)]
    b, info_b = env.reset(seed=7)
    rewards_b = [env.step(np.full(4, 0.5))[1] for _ in range(20)]
    assert info_a["twin"] == info_b["twin"] and rewards_a == rewards_b
    assert all(np.array_equal(a[k], b[k]) for k in a)
    _obs, info = env.reset(options={"twin": 5})
    assert info["twin"] == 5 and {k: info["sim"][k] for k in mc.load(path).twin(5)} == mc.load(path).twin(5)


def test_the_reward_is_minus_the_tool_error_minus_the_weighted_effort():
    env = gym_env.QArmTrackEnv(scenario="nominal", duration_s=0.05, error_scale_m=2e-3, effort_weight=0.5)
    env.reset(seed=0)
    for _ in range(10):
        _obs, reward, terminated, truncated, info = env.step(np.array([3.0, -2.0, 1.0, 0.0]))
    assert env.twin is not None and not terminated
    ref = env._at(env.k)
    error = float(np.linalg.norm(forward(env.twin.q) - forward(ref.position)))
    assert info["tool_error_m"] == error
    assert reward == pytest.approx(-error / 2e-3 - 0.5 * float(np.sum(info["duty"] ** 2)), abs=1e-12)
    steps = 10
    while not truncated:
        *_rest, truncated, _info = env.step(np.zeros(4))
        steps += 1
    assert steps == 25  # 0.05 s at 500 Hz


def test_a_policy_goes_through_batch_mode_as_its_controller_does(monkeypatch):
    """docs/own_controller.md's example: PdGravity wrapped as a policy gives PdGravity's run bit for bit,
    and the environment runs it to the same tracking."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    as_policy = load_factory(f"{EXAMPLE / 'policy.py'}:make_controller")
    direct = load_factory(f"{EXAMPLE / 'pd_gravity.py'}:PdGravity")
    ref = mc.reference_for(1.0)
    a = run_batch(QArmTwin(TwinConfig()), as_policy(), ref, 1.0)
    b = run_batch(QArmTwin(TwinConfig()), direct(), ref, 1.0)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.q, b.q)
    policy_module = sys.modules.get("policy") or __import__("policy")
    env = gym_env.QArmTrackEnv(duration_s=1.0)
    obs, _ = env.reset(seed=0)
    policy, errors, done = policy_module.PdGravityPolicy(), [], False
    while not done:
        obs, _r, terminated, truncated, info = env.step(policy(obs))
        errors.append(info["tool_error_m"])
        done = terminated or truncated
    assert max(errors[250:]) < 0.02
