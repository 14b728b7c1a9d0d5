"""A Gymnasium environment of the twin tracking the paper's circle, and the adapter that puts a policy
through everything the package judges its controllers by.

    import gymnasium as gym
    env = gym.make("qarm_ehgo/QArmTrack-v0", scenario="disturbance")

(registered when gymnasium is imported, in the package's pip install: experiment.gym_registration;
elsewhere import this module first, or gym.make("ehgo_control.experiment.gym_env:qarm_ehgo/QArmTrack-v0")).

The twin (qarm_sim.twin) in batch mode at its control rate (500 Hz), one step() per period:
- observation (a Dict): `y`, the encoder angles (rad, 4); `reference`, the reference window the
  controller node is given: `horizon` points from now at one per period, each (r1, r1_dot, r1_ddot)
  per joint (shape horizon x 3 x 4); with `ground_truth=True` also `q` and `qd`, the true state;
- action: u per joint, the PWM command's units (duty v = xi u), within +-S (eq. 19's S, the shipped
  controllers' DEFAULT_SATURATION);
- reward: -(tool error / error_scale_m) - effort_weight * sum over joints of duty^2, with the tool
  error |FK(q) - FK(r)| at the period's end; defaults 1 mm and 1.0: one mm of error costs as much
  as a full duty on one joint for one period;
- episodes: the scenario's duration (truncated there); the scenario's sim parameters
  (config/scenarios/*.yaml, as run_experiment); with `robustness=FILE` (config/robustness/*.yaml,
  as scripts/robustness) each reset draws a twin of that file: twin i is scripts/robustness's twin i,
  i from reset(seed=...)'s generator, or `options={"twin": i}`.

`PolicyController(policy)` is a controller of the batch protocol (control.types.Controller) whose
u is `policy(observation)`, the observation built as the environment builds it (horizon 1: the
batch protocol gives the present reference), so a policy goes through run_batch, scripts/robustness
(--controller-class), the tuner and, in ehgo_control.nodes.batch_node, run_experiment
--controller-exe, as the EHGO does.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ehgo_control import scenarios
from ehgo_control.control.gains import DEFAULT_SATURATION
from ehgo_control.control.types import ControlStep, Reference
from ehgo_control.experiment.gym_registration import ENV_ID as ENV_ID
from ehgo_control.experiment.gym_registration import register
from ehgo_control.experiment.studies import monte_carlo as mc
from qarm_sim.kinematics import forward
from qarm_sim.specs import JOINT_LOWER, JOINT_UPPER, N_ARM
from qarm_sim.twin import QArmTwin

Vec = NDArray[np.float64]
Observation = dict[str, Vec]
Policy = Callable[[Observation], Sequence[float] | Vec]


def observation(y: Sequence[float] | Vec, window: Sequence[Reference],
                truth: tuple[Vec, Vec] | None = None) -> Observation:
    """What a policy sees: the encoder angles and the reference window (and, asked for, the true state)."""
    obs = {"y": np.asarray(y, dtype=np.float64),
           "reference": np.array([[r.position, r.velocity, r.acceleration] for r in window], dtype=np.float64)}
    if truth is not None:
        obs["q"], obs["qd"] = truth
    return obs


class QArmTrackEnv(gym.Env[Observation, Vec]):
    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - gymnasium's own class attribute

    def __init__(self, scenario: str = "nominal", robustness: str | None = None, horizon: int = 10,
                 ground_truth: bool = False, duration_s: float | None = None, error_scale_m: float = 1e-3,
                 effort_weight: float = 1.0, saturation: Sequence[float] = DEFAULT_SATURATION) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.scenario = scenarios.load(scenario)
        self.dist = mc.load(robustness) if robustness else None
        self.duration_s = float(duration_s or self.scenario.duration_s)
        self.horizon, self.ground_truth = int(horizon), bool(ground_truth)
        self.error_scale_m, self.effort_weight = float(error_scale_m), float(effort_weight)
        self.saturation = np.asarray(saturation, dtype=np.float64)
        self.reference = mc.reference_for(self.duration_s + horizon / 500.0)
        self.action_space = spaces.Box(-self.saturation, self.saturation, dtype=np.float64)
        lo, hi = np.array(JOINT_LOWER) - 0.5, np.array(JOINT_UPPER) + 0.5
        obs: dict[str, spaces.Space[Any]] = {
            "y": spaces.Box(lo, hi, dtype=np.float64),
            "reference": spaces.Box(-np.inf, np.inf, (self.horizon, 3, N_ARM), dtype=np.float64)}
        if self.ground_truth:
            obs["q"] = spaces.Box(lo, hi, dtype=np.float64)
            obs["qd"] = spaces.Box(-np.inf, np.inf, (N_ARM,), dtype=np.float64)
        self.observation_space = cast("spaces.Space[Observation]", spaces.Dict(obs))
        self.twin: QArmTwin | None = None
        self.k = 0
        self.steps = round(self.duration_s * 500.0)
        self.twin_index: int | None = None

    def _sim(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        sim = dict(self.scenario.sim)
        if self.dist is None:
            sim["seed"] = int(self.np_random.integers(0, 2**31 - 1))
            return sim
        i = int((options or {}).get("twin", self.np_random.integers(0, 2**31 - 1)))
        self.twin_index = i
        return {**sim, **self.dist.twin(i)}

    def _at(self, k: int) -> Reference:
        """The reference at period k, on the sampled grid's own times."""
        assert self.twin is not None
        return self.reference((k * self.twin.config.period_ns) * 1e-9)

    def _window(self) -> list[Reference]:
        return [self._at(self.k + i) for i in range(self.horizon)]

    def _obs(self) -> Observation:
        assert self.twin is not None
        truth = (self.twin.q, self.twin.qd) if self.ground_truth else None
        return observation(self.twin.read_encoders(self.twin.q), self._window(), truth)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Observation, dict]:
        super().reset(seed=seed)
        sim = self._sim(options)
        self.twin = QArmTwin(mc.twin_config(sim, "ehgo"))
        self.steps = round(self.duration_s * self.twin.config.control_rate_hz)
        self.k = 0
        return self._obs(), {"twin": self.twin_index, "sim": sim}

    def step(self, action: Vec) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        twin = self.twin
        if twin is None:
            raise RuntimeError("call reset() before step()")
        u = np.clip(np.asarray(action, dtype=np.float64), -self.saturation, self.saturation)
        twin.set_u(u)
        truth = twin.step()
        self.k += 1
        ref = self._at(self.k)
        error = float(np.linalg.norm(forward(twin.q) - forward(ref.position)))
        effort = float(np.sum(truth.duty ** 2))
        reward = -error / self.error_scale_m - self.effort_weight * effort
        info = {"tool_error_m": error, "duty": truth.duty.copy(), "t": self.k * twin.period_s}
        return self._obs(), reward, False, self.k >= self.steps, info


class PolicyController:
    """A policy (observation -> u) as a controller of the batch protocol (control.types.Controller)."""

    def __init__(self, policy: Policy, saturation: Sequence[float] = DEFAULT_SATURATION) -> None:
        self.policy = policy
        self.saturation = np.asarray(saturation, dtype=np.float64)
        self.started = False

    def step(self, stamp_ns: int, y: Sequence[float], ref: Reference) -> ControlStep:
        obs = observation(y, [ref])
        u_raw = np.asarray(self.policy(obs), dtype=np.float64)
        u = np.clip(u_raw, -self.saturation, self.saturation)
        first, self.started = not self.started, True
        nan = np.full(len(u), np.nan)
        return ControlStep(stamp_ns, u, u_raw, ref.position - obs["y"], nan, obs["y"], nan, nan, first)


register()
