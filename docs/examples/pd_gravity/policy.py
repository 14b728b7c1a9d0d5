"""The PD-with-gravity example as a policy (observation -> u), as a learned policy would be given, with no
training: the Gymnasium environment runs it, and PolicyController puts it through everything else.

    env = gym.make("qarm_ehgo/QArmTrack-v0")         # registered when gymnasium is imported
    obs, _ = env.reset(seed=0); u = policy(obs)      # a policy sees what the controller node sees

    ./scripts/robustness --twins 16 --controller-class docs/examples/pd_gravity/policy.py:make_controller
    ./scripts/run_experiment --controller-exe \
        "python -m ehgo_control.nodes.batch_node docs/examples/pd_gravity/policy.py:make_controller"
"""

from __future__ import annotations

import numpy as np
from pd_gravity import PdGravity  # the law beside this file (found as --controller-class loads a file)

from ehgo_control.control.types import Reference
from ehgo_control.experiment.gym_env import Observation, PolicyController

PERIOD_NS = 2_000_000  # the environment's and the twin's 500 Hz


class PdGravityPolicy:
    """u = policy(observation): PdGravity on the observation's angles and the window's first point."""

    def __init__(self, omega: float = 20.0) -> None:
        self.law = PdGravity(omega=omega)
        self.k = 0

    def __call__(self, obs: Observation) -> np.ndarray:
        r = obs["reference"][0]  # (r1, r1_dot, r1_ddot) per joint, now
        out = self.law.step(self.k * PERIOD_NS, obs["y"], Reference(r[0], r[1], r[2]))
        self.k += 1
        return out.u


def make_controller() -> PolicyController:
    """The policy as a controller of the batch protocol (for --controller-class and batch_node)."""
    return PolicyController(PdGravityPolicy())
