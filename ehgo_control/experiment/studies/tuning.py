"""Gain tuning without ROS: the search spaces, the training set, the two objectives, the front.

A trial's gains are scored on every scenario of a training file (config/tuning/train.yaml),
and on any twins it draws from a robustness file under a seed of its own (`twins:`,
config/tuning/train_twins.yaml), in batch mode: the EHGO's twins stepped as one by run_sweep,
the PID's by run_batch. The objectives are the worst case over the scenarios of the tool's
max error after the transient, and of the effort (total variation of u per second, all
joints). Optuna (scripts/tune, experiment/tune.py) searches; this module only evaluates.

Search spaces (one trial = one dict of these names):
- EHGO: the observer bandwidth 1/epsilon_k per arm joint, one ratio rho for the sigma pole,
  alpha1, alpha2. The observer's characteristic polynomial (eq. 18, normalised by epsilon)
  is placed as (s + 1)^2 (s + rho): gamma1 = 2 + rho, gamma2 = 1 + 2 rho, gamma3 = rho,
  Hurwitz for every rho > 0. rho < 1 makes the sigma estimate slower than the velocity's.
- Cascade ESO: the EHGO's space for its level 1 (bandwidth, rho, alpha1, alpha2), and the ratio of
  level 2's bandwidth to level 1's (observer.CascadeEso).
- Kalman filter with an internal model of the disturbance (`tone`, mode kalman): the filter's space and one
  tone_rate for joints 1-3 (control.kalman, control.tone), and the tone's detection gate (its peak-to-floor
  ratio; near 1 the tone is always in); sigma's rate may go lower, as the tone carries the sinusoid.
- PID: the bandwidth omega_k per arm joint and one ratio kappa for the integral pole,
  error poles (s + omega)^2 (s + kappa omega), and the derivative filter.
The wrist keeps the base file's gains (it does not move the tool point).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ehgo_control import scenarios
from ehgo_control.control.controllers import KALMAN_DEFAULTS, nominal_path
from ehgo_control.experiment.studies import monte_carlo as mc
from qarm_ros.files import config_file, key_text, yaml_mapping
from qarm_sim.specs import ARM_JOINTS

ARM = ARM_JOINTS[:3]
# name: (low, high); all drawn log-uniform.
SPACES: dict[str, dict[str, tuple[float, float]]] = {
    "ehgo": {**{f"{j}.bandwidth": (40.0, 250.0) for j in ARM}, "sigma_ratio": (0.1, 2.0),
             "alpha1": (5.0, 60.0), "alpha2": (5.0, 60.0)},
    # level 1's bandwidth and poles as the EHGO's; level 2 at cascade_ratio times it (observer.CascadeEso)
    "cascade": {**{f"{j}.bandwidth": (20.0, 200.0) for j in ARM}, "sigma_ratio": (0.1, 2.0),
                "alpha1": (5.0, 60.0), "alpha2": (5.0, 60.0), "cascade_ratio": (1.5, 5.0)},
    # the model-assisted EHGO: sigma carries only the model's mismatch, so lower bandwidths may do
    "model": {**{f"{j}.bandwidth": (15.0, 200.0) for j in ARM}, "sigma_ratio": (0.1, 2.0),
              "alpha1": (5.0, 60.0), "alpha2": (5.0, 60.0)},
    # the Kalman filter that fuses the speed reading (control.kalman): sigma's rate per joint and the noise
    # levels it assumes; the law's poles as the EHGO's
    "kalman": {**{f"{j}.sigma_rate": (5.0, 2000.0) for j in ARM}, "angle_std": (1e-5, 1e-2),
               "speed_std": (1e-3, 2.0), "alpha1": (5.0, 60.0), "alpha2": (5.0, 60.0)},
    "tone": {**{f"{j}.sigma_rate": (1.0, 500.0) for j in ARM}, "angle_std": (1e-4, 1e-2),
             "speed_std": (1e-3, 0.5), "alpha1": (5.0, 60.0), "alpha2": (5.0, 60.0), "tone_rate": (10.0, 1000.0),
             "tone_gate": (1.0, 300.0)},
    "pid": {**{f"{j}.bandwidth": (5.0, 60.0) for j in ARM}, "integral_ratio": (0.05, 1.0),
            "filter_rad_s": (40.0, 400.0)},
}
MODES = {"tone": "kalman"}  # a space's controller mode where the two names differ
TRAIN_KEYS = {"scenarios", "noisy", "twins", "duration_s", "transient_s"}
TRAIN_SEED = 1  # the noise seed of a `noisy` entry, as the shipped noisy scenario's (encoder-noise); the noise
# study draws others


class TrainingError(ValueError):
    """A training file that cannot be used; names the file and the key."""


def observer_gammas(rho: float) -> tuple[float, float, float]:
    """gamma of eq. (18) placing the normalised observer poles at (s + 1)^2 (s + rho)."""
    return 2.0 + rho, 1.0 + 2.0 * rho, rho


def pid_gains(omega: float, kappa: float) -> tuple[float, float, float]:
    """(kp, ki, kd) with error poles (s + omega)^2 (s + kappa omega)."""
    w, wi = omega, kappa * omega
    return w * w + 2.0 * w * wi, w * w * wi, 2.0 * w + wi


def load_space(path: Path | str) -> dict[str, tuple[float, float]]:
    """A user's search space: a YAML mapping of factory keyword -> [low, high] (searched log-uniform, > 0)."""
    path = Path(path)
    data = yaml_mapping(path, TrainingError, "parameter -> [low, high]")
    if not data:
        raise TrainingError(f"{path}: expected a mapping of parameter -> [low, high]")
    out = {}
    for name, bounds in data.items():
        ok = (isinstance(bounds, list) and len(bounds) == 2
              and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds))
        if not ok or not 0 < bounds[0] < bounds[1] or not all(math.isfinite(b) for b in bounds):
            raise TrainingError(f"{path}: {key_text(name)}: expected [low, high] with 0 < low < high, got {bounds!r}")
        out[str(name)] = (float(bounds[0]), float(bounds[1]))
    return out


def gain_values(controller: str, params: Mapping[str, float], base: Mapping[str, Any]) -> dict[str, Any]:
    """The controller's flat `<joint>.<gain>` values for one trial, over `base` (a gain set's values).

    For "own" (a user's controller), `base` holds its factory and the trial's params go to it.
    """
    out = dict(base)
    if controller == "own":
        out["params"] = dict(params)
        return out
    if controller in ("ehgo", "cascade", "model"):
        if controller == "cascade":
            out["cascade_ratio"] = float(params["cascade_ratio"])
        g1, g2, g3 = observer_gammas(float(params["sigma_ratio"]))
        for j in ARM:
            out.update({f"{j}.epsilon": 1.0 / float(params[f"{j}.bandwidth"]), f"{j}.gamma1": g1,
                        f"{j}.gamma2": g2, f"{j}.gamma3": g3, f"{j}.alpha1": float(params["alpha1"]),
                        f"{j}.alpha2": float(params["alpha2"])})
    elif controller in ("kalman", "tone"):
        if controller == "tone":
            tones = list(out.get("kalman_tone_rate", KALMAN_DEFAULTS["kalman_tone_rate"]))
            out["kalman_tone_rate"] = [float(params["tone_rate"])] * len(ARM) + tones[len(ARM):]
            out["kalman_tone_gate"] = float(params["tone_gate"])
        rates = list(out.get("kalman_sigma_rate", KALMAN_DEFAULTS["kalman_sigma_rate"]))
        for k, j in enumerate(ARM):
            rates[k] = float(params[f"{j}.sigma_rate"])
            out.update({f"{j}.alpha1": float(params["alpha1"]), f"{j}.alpha2": float(params["alpha2"])})
        out.update({"kalman_sigma_rate": rates, "kalman_angle_std": float(params["angle_std"]),
                    "kalman_speed_std": float(params["speed_std"])})
    elif controller == "pid":
        for j in ARM:
            kp, ki, kd = pid_gains(float(params[f"{j}.bandwidth"]), float(params["integral_ratio"]))
            out.update({f"{j}.pid_kp": kp, f"{j}.pid_ki": ki, f"{j}.pid_kd": kd,
                        f"{j}.pid_filter_rad_s": float(params["filter_rad_s"])})
    else:
        raise ValueError(f"tuning covers {sorted(SPACES)}, not {controller!r}")
    return out


def start_params(controller: str, values: Mapping[str, Any]) -> dict[str, float]:
    """The inverse of gain_values for the Kalman spaces: a gain set's point in `controller`'s space, clipped
    to its bounds, for a study to start from (scripts/tune --start)."""
    if controller not in ("kalman", "tone"):
        raise TrainingError(f"--start covers the kalman and tone spaces, not {controller!r}")
    v = {**KALMAN_DEFAULTS, **values}
    point = {f"{j}.sigma_rate": float(v["kalman_sigma_rate"][k]) for k, j in enumerate(ARM)}
    point.update(angle_std=float(v["kalman_angle_std"]), speed_std=float(v["kalman_speed_std"]),
                 alpha1=float(v[f"{ARM[0]}.alpha1"]), alpha2=float(v[f"{ARM[0]}.alpha2"]))
    if controller == "tone":
        point.update(tone_rate=float(v["kalman_tone_rate"][0]), tone_gate=float(v["kalman_tone_gate"]))
    return {k: min(max(x, SPACES[controller][k][0]), SPACES[controller][k][1]) for k, x in point.items()}


@dataclass
class TrainingSet:
    """The scenarios a trial is scored on, as twins (sim parameters), and the run length."""

    names: list[str]
    sims: list[dict[str, Any]]
    duration_s: float = 10.0
    transient_s: float = 2.0
    source: str = ""


def load_training(path: Path | str) -> TrainingSet:
    path = Path(path)
    data = yaml_mapping(path, TrainingError, str(sorted(TRAIN_KEYS)), known=TRAIN_KEYS)
    names = data.get("scenarios", [] if "twins" in data else None)
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or not (names or "twins" in data):
        raise TrainingError(f"{path}: scenarios must be a non-empty list of scenario names (or give twins)")
    try:
        loaded = [scenarios.load(n) for n in names]
        duration, transient = float(data.get("duration_s", 10.0)), float(data.get("transient_s", 2.0))
    except (scenarios.ScenarioError, TypeError, ValueError) as exc:
        raise TrainingError(f"{path}: {exc}") from None
    if not 0.0 <= transient < duration:
        raise TrainingError(f"{path}: need 0 <= transient_s < duration_s, got {transient}, {duration}")
    bad = [s.name for s in loaded if s.trajectory]
    if bad:
        raise TrainingError(f"{path}: scenarios {bad} change the trajectory; training runs the paper's circle")
    names, sims = [s.name for s in loaded], [dict(s.sim) for s in loaded]
    for name, sim in [*noisy_entries(data.get("noisy", {}), path), *twin_entries(data.get("twins"), path)]:
        names.append(name)
        sims.append(sim)
    return TrainingSet(names=names, sims=sims, duration_s=duration, transient_s=transient, source=str(path))


def twin_entries(twins: Any, path: Path) -> list[tuple[str, dict[str, Any]]]:
    """A training file's `twins: {draws: FILE, seed: S, n: N}`: twins 0..N-1 of a robustness file's
    distributions (monte_carlo.Distributions) drawn with seed S in place of the file's, so that a study
    trains on the distribution without seeing the twins `scripts/robustness` scores (its file's seed)."""
    if twins is None:
        return []
    keys = {"draws", "seed", "n"}
    if not isinstance(twins, dict) or set(twins) != keys:
        raise TrainingError(f"{path}: twins needs exactly {sorted(keys)}, got {twins!r}")
    try:
        dist = mc.load(config_file(str(twins["draws"])))
        seed, n = int(twins["seed"]), int(twins["n"])
    except (mc.DistributionError, OSError, TypeError, ValueError) as exc:
        raise TrainingError(f"{path}: twins: {exc}") from None
    if not 1 <= n <= 10000 or seed == dist.seed:
        raise TrainingError(f"{path}: twins needs n within 1..10000 and a seed other than the draws' own "
                            f"({dist.seed}: the twins robustness scores), got n {n}, seed {seed}")
    try:
        drawn = dist.with_seed(seed).twins(n)
    except mc.DistributionError as exc:  # a negative seed
        raise TrainingError(f"{path}: twins: {exc}") from None
    return [(f"twin-{seed}-{i}", sim) for i, sim in enumerate(drawn)]


def noisy_entries(noisy: Any, path: Path) -> list[tuple[str, dict[str, Any]]]:
    """A training file's `noisy: {SCENARIO: [COUNTS, ...]}`: that scenario again at each level of Gaussian
    encoder noise (counts, std, before the 12-bit quantisation), named SCENARIO-noise-COUNTS, seed TRAIN_SEED."""
    if not isinstance(noisy, dict) or not all(isinstance(v, list) and v for v in noisy.values()):
        raise TrainingError(f"{path}: noisy must map scenario names to non-empty lists of noise levels (counts)")
    out = []
    for name, levels in noisy.items():
        try:
            base = scenarios.load(str(name))
            counts = [float(c) for c in levels]
        except (scenarios.ScenarioError, TypeError, ValueError) as exc:
            raise TrainingError(f"{path}: noisy: {exc}") from None
        if base.trajectory or any(not (math.isfinite(c) and c > 0.0) for c in counts):
            raise TrainingError(f"{path}: noisy: {name} needs the paper's circle and noise levels > 0, got {counts}")
        out += [(f"{base.name}-noise-{c:g}", {**scenarios.with_encoder_noise(base.sim, c), "seed": TRAIN_SEED})
                for c in counts]
    return out


def evaluate(controller: str, values: Mapping[str, Any], train: TrainingSet, client: Any = None) -> dict[str, Any]:
    """Score one gain set on every training scenario: per scenario and the two worst cases.

    With a Dask `client`, the scenarios are cut into one chunk per worker; the scores are the same.
    """
    reference = mc.reference_for(train.duration_s)
    claims: dict[str, float] = {}
    rest = (train.duration_s, train.transient_s, claims, reference)
    controller = MODES.get(controller, controller)
    if client is None:
        scores, _elapsed = mc.run_chunk(controller, values, train.sims, *rest)
    else:
        size = -(-len(train.sims) // max(1, len(client.scheduler_info()["workers"])))
        futures = [client.submit(mc.run_chunk, controller, values, train.sims[i:i + size], *rest, pure=False)
                   for i in range(0, len(train.sims), size)]
        scores = [s for f in futures for s in f.result()[0]]
    per = {n: {"ee_error_max_mm": 1000.0 * s["ee_error_max_m"], "u_tv_per_s": float(s["u_tv_per_s"])}
           for n, s in zip(train.names, scores, strict=True)}
    worst_err = max(v["ee_error_max_mm"] for v in per.values())
    worst_tv = max(v["u_tv_per_s"] for v in per.values())
    if not (math.isfinite(worst_err) and math.isfinite(worst_tv)):
        worst_err, worst_tv = math.inf, math.inf
    return {"per_scenario": per, "worst_error_mm": worst_err, "worst_tv_per_s": worst_tv}


def against(per: Mapping[str, Mapping[str, float]], opponent: Mapping[str, Mapping[str, float]]) -> list[float]:
    """Issue 26's target on the training set as two constraints (feasible when <= 0): the worst ratio over the
    scenarios of the tool error to the opponent's, less 1, and of TV(u) to the opponent's, less 1. Feasible:
    at or below the opponent's error in every scenario, at no more TV(u). `per` and `opponent` are
    evaluate()'s per_scenario of the same training set."""
    if set(per) != set(opponent):
        raise TrainingError(f"the opponent was scored on {sorted(opponent)}, not on {sorted(per)}")
    ratio = {k: max(per[s][m] / max(opponent[s][m], 1e-12) for s in per) for k, m in
             (("error", "ee_error_max_mm"), ("tv", "u_tv_per_s"))}
    return [ratio["error"] - 1.0, ratio["tv"] - 1.0]


INFORMED = ("kalman_nominal", "pid_use_speed", "pid_nominal", "nominal_model")


def informed_values(observer: Mapping[str, Any], pid: Mapping[str, Any]) -> dict[str, Any]:
    """What the two studies' bases told their controllers beyond the gains (INFORMED): the observer's
    kalman_nominal, the PID's pid_use_speed and pid_nominal, and the nominal model that both of them use.
    Refused (TrainingError) when both use a nominal model and name different files: not equally informed."""
    uses = {"observer": bool(observer.get("kalman_nominal")) or observer.get("mode") == "model",
            "pid": bool(pid.get("pid_nominal"))}
    names = {side: str(v.get("nominal_model", "")) for side, v in (("observer", observer), ("pid", pid))}
    if all(uses.values()) and nominal_path(names["observer"]).resolve() != nominal_path(names["pid"]).resolve():
        raise TrainingError(f"the two studies' bases name different nominal models: {names}")
    out = {k: pid[k] for k in ("pid_use_speed", "pid_nominal") if k in pid}
    if observer.get("kalman_nominal"):
        out["kalman_nominal"] = True
    model = names["observer"] if uses["observer"] else names["pid"] if uses["pid"] else ""
    if model:
        out["nominal_model"] = model
    return out


def pareto(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the non-dominated points (both coordinates minimised), by the first coordinate."""
    front = [i for i, (a, b) in enumerate(points)
             if not any((c <= a and d <= b) and (c < a or d < b) for c, d in points)]
    return sorted(front, key=lambda i: points[i])


def best_compromise(points: Sequence[tuple[float, float]], front: Sequence[int]) -> int:
    """The front point nearest the ideal one, each objective divided by its best value on the front."""
    best_a = min(points[i][0] for i in front)
    best_b = min(points[i][1] for i in front)
    return min(front, key=lambda i: math.hypot(points[i][0] / best_a - 1.0, points[i][1] / best_b - 1.0))


def at_effort(points: Sequence[tuple[float, float]], front: Sequence[int], budget: float) -> int | None:
    """The front point with the lowest error whose effort is at most `budget`; None if there is none."""
    within = [i for i in front if points[i][1] <= budget]
    return min(within, key=lambda i: points[i][0]) if within else None


def head_to_head(rows: Sequence[tuple[float, float, float, float]]) -> tuple[list[int], int]:
    """Issue 26's count over points (variant error, opponent error, variant TV(u), opponent TV(u)): the
    indices where the variant's error is above its opponent's, and at how many points its TV(u) is no higher."""
    behind = [i for i, (e, e_opp, _tv, _tv_opp) in enumerate(rows) if e > e_opp]
    return behind, sum(tv <= tv_opp for _e, _e_opp, tv, tv_opp in rows)


def at_effort_everywhere(errors: Sequence[float], efforts: Sequence[dict[str, float]],
                         budget: dict[str, float]) -> int | None:
    """The index of the lowest error among those whose effort is at most `budget`'s in every one of budget's
    scenarios (efforts[i]: scenario -> effort, as budget); None if there is none. A stricter match than
    at_effort's worst case: no more effort in any scenario."""
    within = [i for i, e in enumerate(efforts) if all(s in e and e[s] <= b for s, b in budget.items())]
    return min(within, key=lambda i: errors[i]) if within else None
