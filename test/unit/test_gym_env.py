"""The Gymnasium environment (qarm_ehgo/QArmTrack-v0) and the policy adapter, without ROS."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import REPO
from gymnasium.utils.env_checker import check_env

from ehgo_control.control.batch import run_batch
from ehgo_control.control.controllers import load_factory
from ehgo_control.experiment import gym_env, gym_registration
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


def _fresh(code: str, cwd: Path = REPO.parent, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=cwd, env={**os.environ, **env})


def test_the_hook_registers_the_id_when_gymnasium_is_imported_and_imports_nothing_before():
    res = _fresh(
        "import sys\n"
        "from ehgo_control.experiment import gym_registration as g\n"
        "g.install_hook(); g.install_hook()\n"
        "assert not {'gymnasium', 'numpy', 'mujoco', 'typing'} & set(sys.modules), sorted(sys.modules)\n"
        "import gymnasium\n"
        "assert g.ENV_ID in gymnasium.registry and 'mujoco' not in sys.modules\n"
        "assert sum(isinstance(f, g._AfterGymnasium) for f in sys.meta_path) == 0\n"
        "env = gymnasium.make(g.ENV_ID, duration_s=0.01)\n"
        "print(type(env.unwrapped).__name__, env.reset(seed=3)[0]['y'].shape)\n",
        PYTHONPATH=str(REPO), PYTHONNOUSERSITE="1")
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["QArmTrackEnv", "(4,)"]


def test_the_installed_package_registers_the_id_in_a_fresh_interpreter():
    """The issue's `gymnasium.make("qarm_ehgo/QArmTrack-v0")` with nothing imported first: the .pth the pip
    install puts in site-packages, and the `gymnasium.envs` entry point for Gymnasium releases that load them."""
    dist = importlib.metadata.distribution("qarm_ehgo")
    points = [e for e in dist.entry_points if e.group == "gymnasium.envs"]
    assert [(e.name, e.value) for e in points] == [("qarm_ehgo", "ehgo_control.experiment.gym_registration:register")]
    assert any(str(f).endswith("qarm_ehgo_gym.pth") for f in dist.files or [])
    res = _fresh("import gymnasium as gym\n"
                 "env = gym.make('qarm_ehgo/QArmTrack-v0', scenario='disturbance', duration_s=0.02)\n"
                 "obs, info = env.reset(seed=0)\n"
                 "print(env.spec.entry_point, sorted(obs))\n")
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [gym_registration.ENTRY_POINT, "['reference',", "'y']"]
    # what the .pth imported at start is forgotten: in the checkout, python imports the checkout's package
    res = _fresh("import ehgo_control, gymnasium\n"
                 "print(ehgo_control.__file__, 'qarm_ehgo/QArmTrack-v0' in gymnasium.registry)", cwd=REPO)
    assert res.returncode == 0 and res.stdout.split() == [str(REPO / "ehgo_control" / "__init__.py"), "True"], res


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
