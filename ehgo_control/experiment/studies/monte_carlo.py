"""Monte-Carlo over uncertain twins, without ROS: the draws, one chunk of runs, the statistics.

A twin is a dict of sim parameters (the names of config/qarm_sim.yaml and of a scenario's
`sim:`), drawn from the distributions of a YAML file (config/robustness/default.yaml).
Twin i draws from its own stream numpy.random.default_rng((seed, i)), so a twin is the
same whatever N, the chunking or the machine that runs it. `run_chunk` is the unit of
work a Dask worker gets: a chunk of twins under one controller, run by run_sweep where
the controller is banked (EHGO, no sigma), else by run_batch twin after twin.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehgo_control.analysis.metrics import effort_metrics
from ehgo_control.control.batch import BatchResult, run_batch, run_sweep, sampled_circle
from ehgo_control.control.controllers import make_controller
from ehgo_control.control.gains import gains_from
from ehgo_control.control.reference import SampledReference
from qarm_ros.files import key_text, yaml_mapping
from qarm_sim.kinematics import tool_points
from qarm_sim.specs import ARM_JOINTS, N_ARM
from qarm_sim.twin import TWIN_PARAMS, QArmTwin, TwinConfig

KINDS = ("uniform", "integers", "value")
FILE_KEYS = {"seed", "duration_s", "transient_s", "chunk", "claims", "draw"}
BANKED = ("ehgo", "no_sigma")
ARM = 3  # the joints that move the tool


class DistributionError(ValueError):
    """A robustness file that cannot be used; names the file and the key."""


@dataclass(frozen=True)
class Spec:
    """How one sim parameter is drawn."""

    name: str
    kind: str
    args: Any
    per_joint: bool = False

    def draw(self, rng: np.random.Generator) -> Any:
        size = N_ARM if self.per_joint else None
        if self.kind == "uniform":
            x = rng.uniform(self.args[0], self.args[1], size)
            return [float(v) for v in x] if self.per_joint else float(x)
        if self.kind == "integers":
            n = rng.integers(self.args[0], self.args[1], size, endpoint=True)
            return [int(v) for v in n] if self.per_joint else int(n)
        return self.args


@dataclass
class Distributions:
    """The contents of a robustness file."""

    specs: list[Spec]
    seed: int = 0
    duration_s: float = 10.0
    transient_s: float = 2.0
    chunk: int = 16
    claims: dict[str, float] = field(default_factory=dict)
    source: str = ""

    def twin(self, i: int) -> dict[str, Any]:
        """The sim parameters of twin i (its encoder-noise seed included)."""
        rng = np.random.default_rng((self.seed, i))
        out = {s.name: s.draw(rng) for s in self.specs}
        out["seed"] = int(rng.integers(0, 2**31 - 1))
        return out

    def twins(self, n: int) -> list[dict[str, Any]]:
        return [self.twin(i) for i in range(n)]

    def with_seed(self, seed: int) -> Distributions:
        """The same distributions drawn under another seed (twin i from (seed, i))."""
        if not seed >= 0:
            raise DistributionError(f"seed must be >= 0, got {seed}")
        return dataclasses.replace(self, seed=int(seed))

    def with_duration(self, duration_s: float) -> Distributions:
        """The same draws run for `duration_s`; shorter than the transient, the second half is scored."""
        if not duration_s > 0.0:
            raise DistributionError(f"duration must be > 0 s, got {duration_s}")
        transient = self.transient_s if duration_s > self.transient_s else 0.5 * duration_s
        return dataclasses.replace(self, duration_s=float(duration_s), transient_s=transient)


def _spec(path: str, name: str, raw: Any) -> Spec:
    where = f"{path}: draw.{key_text(name)}"
    if name not in SIM_NAMES:
        raise DistributionError(f"{where}: not a twin parameter; known: {sorted(SIM_NAMES)}")
    if not isinstance(raw, dict):
        raise DistributionError(f"{where}: expected a mapping like {{uniform: [low, high]}}")
    kinds = [k for k in raw if k in KINDS]
    unknown = sorted(set(raw) - set(KINDS) - {"per_joint"})
    if unknown or len(kinds) != 1:
        raise DistributionError(f"{where}: give exactly one of {KINDS} (and per_joint), got {sorted(raw)}")
    kind, args, per_joint = kinds[0], raw[kinds[0]], bool(raw.get("per_joint", False))
    if kind in ("uniform", "integers"):
        if not isinstance(args, list) or len(args) != 2:
            raise DistributionError(f"{where}: {kind} needs [low, high] with low <= high, got {args!r}")
        lows, highs = (_per_joint_bound(a, per_joint) for a in args)
        if lows is None or highs is None or bool(np.any(np.asarray(lows) > np.asarray(highs))):
            raise DistributionError(f"{where}: {kind} needs [low, high] with low <= high (with per_joint, each "
                                    f"may be a list of {N_ARM}), got {args!r}")
        if kind == "integers" and not all(float(a).is_integer() for a in (*lows, *highs)):
            raise DistributionError(f"{where}: integers needs whole bounds, got {args!r}")
    spec = Spec(name, kind, args, per_joint)
    try:  # every value the spec can give must make a valid twin: try its bounds
        for probe in _bounds(spec):
            TwinConfig.from_params({name: probe})
    except (TypeError, ValueError) as exc:
        raise DistributionError(f"{where}: {exc}") from None
    return spec


def _per_joint_bound(bound: Any, per_joint: bool) -> list[float] | None:
    """A bound as one finite number per drawn value (a number, or with per_joint a list of N_ARM); None if not."""
    values = bound if per_joint and isinstance(bound, list) and len(bound) == N_ARM else [bound]
    ok = all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in values)
    return [float(a) for a in values] if ok else None


def _bounds(spec: Spec) -> list[Any]:
    if spec.kind == "value":
        return [spec.args]
    return [(list(b) if isinstance(b, list) else [b] * N_ARM) if spec.per_joint else b for b in spec.args]


# What a twin may be drawn with: its parameters (qarm_sim.twin) but the rates and the seed (the study's) and the modes.
SIM_NAMES = TWIN_PARAMS - {"control_rate_hz", "physics_rate_hz", "seed", "joint_modes"}


def load(path: Path | str) -> Distributions:
    """Read and check a robustness file; a bad one raises DistributionError naming the key."""
    path = Path(path)
    data = yaml_mapping(path, DistributionError, str(sorted(FILE_KEYS)), known=FILE_KEYS)
    draw = data.get("draw") or {}
    if not isinstance(draw, dict):
        raise DistributionError(f"{path}: draw must be a mapping of sim parameters")
    claims = data.get("claims") or {}
    if not isinstance(claims, dict) or not all(isinstance(v, (int, float)) for v in claims.values()):
        raise DistributionError(f"{path}: claims must map a metric to a number")
    try:
        dist = Distributions([_spec(str(path), str(k), v) for k, v in draw.items()], seed=int(data.get("seed", 0)),
                             duration_s=float(data.get("duration_s", 10.0)),
                             transient_s=float(data.get("transient_s", 2.0)), chunk=int(data.get("chunk", 16)),
                             claims={str(k): float(v) for k, v in claims.items()}, source=str(path))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, DistributionError):
            raise
        raise DistributionError(f"{path}: {exc}") from None
    if not 0.0 <= dist.transient_s < dist.duration_s:
        raise DistributionError(f"{path}: need 0 <= transient_s < duration_s, got {dist.transient_s}, "
                                f"{dist.duration_s}")
    if dist.chunk < 1:
        raise DistributionError(f"{path}: chunk must be >= 1, got {dist.chunk}")
    return dist


# -- one chunk ---------------------------------------------------------------------------------


def twin_config(sim: Mapping[str, Any], mode: str) -> TwinConfig:
    params = dict(sim)
    if mode == "position":
        params["joint_modes"] = ["position"] * N_ARM
    return TwinConfig.from_params(params)


def score(res: BatchResult, mode: str, values: Mapping[str, Any], xi: Sequence[float], transient_s: float,
          claims: Mapping[str, float], tool_ref: np.ndarray) -> dict[str, Any]:
    """One twin's numbers: max errors after the transient (and when the tool's falls), effort, and whether it
    meets `claims`."""
    sel = res.t >= transient_s
    joint_err = np.max(np.abs(res.q[sel, :ARM] - res.r[sel, :ARM]), axis=0)
    ee_all = np.linalg.norm(res.tool[sel] - tool_ref[sel], axis=1)
    ee = float(np.max(ee_all))
    out: dict[str, Any] = {"ee_error_max_m": ee, "ee_error_max_t_s": float(res.t[sel][np.argmax(ee_all)]),
                           "ee_error_rms_m": float(np.sqrt(np.mean(ee_all ** 2))),
                           "joint_error_max_rad": [float(v) for v in joint_err], "u_tv_per_s": None,
                           "u_power_above_20hz": None}
    if mode != "position":
        sat = np.array([float(values.get(f"{j}.saturation", math.inf)) for j in ARM_JOINTS])
        period = res.t[1] - res.t[0]
        eff = effort_metrics(list(ARM_JOINTS), res.t, res.u, res.u_raw, sat, np.asarray(xi, dtype=float),
                             float(period), transient_s)
        out["u_tv_per_s"] = eff["u_tv_per_s"]["total"]
        out["u_power_above_20hz"] = eff["u_power_above_20hz"]["total"]
    measured = {"ee_error_max_m": ee, "joint_error_max_rad": float(joint_err.max())}
    out["meets_claims"] = all(measured.get(k, math.inf) < b for k, b in claims.items())
    return out


def reference_for(duration_s: float) -> SampledReference:
    """The paper's circle sampled at every period of `duration_s`: built once, sent with every chunk."""
    cfg = TwinConfig()
    return sampled_circle(cfg.period_ns, round(duration_s * cfg.control_rate_hz))


def run_chunk(mode: str, values: Mapping[str, Any], sims: Sequence[Mapping[str, Any]], duration_s: float,
              transient_s: float, claims: Mapping[str, float],
              reference: SampledReference | None = None) -> tuple[list[dict[str, Any]], float]:
    """Run every twin of `sims` under one controller; (one score per twin, the chunk's compute seconds)."""
    t0 = time.perf_counter()
    twins = [QArmTwin(twin_config(s, mode)) for s in sims]
    reference = reference if reference is not None else reference_for(duration_s)
    if mode in BANKED:
        gains = gains_from(dict(values))
        results = run_sweep(twins, [gains] * len(twins), reference, duration_s,
                            hold=str(values.get("observer_hold", "foh")), modes=[mode] * len(twins))
    else:
        results = [run_batch(tw, make_controller(mode, values, oracle_twin=tw), reference, duration_s)
                   for tw in twins]
    tool_ref = tool_points(results[0].r)
    scores = [score(res, mode, values, tw.config.xi, transient_s, claims, tool_ref)
              for res, tw in zip(results, twins, strict=True)]
    return scores, time.perf_counter() - t0


# -- statistics ----------------------------------------------------------------------------------


def percentiles(x: Sequence[float] | np.ndarray) -> dict[str, float]:
    a = np.asarray(x, dtype=float)
    return {"p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def p95_interval(x: Sequence[float] | np.ndarray, resamples: int = 2000) -> list[float]:
    """The 95 % interval of the 95th percentile of `x` (scipy's percentile bootstrap, a fixed seed): how far
    another draw of as many twins may put it."""
    from scipy import stats  # only where an interval is asked for

    a = np.asarray(x, dtype=float)
    if a.size < 2 or float(a.std()) == 0.0:
        return [float(np.percentile(a, 95))] * 2
    res = stats.bootstrap((a,), lambda s, axis: np.percentile(s, 95, axis=axis), n_resamples=resamples,
                          method="percentile", random_state=np.random.default_rng(1))
    return [float(res.confidence_interval.low), float(res.confidence_interval.high)]


def summarise(scores: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """p50 / p95 (with its bootstrap interval) / max of the tool error, each joint's error and the effort; the
    share and the number of twins meeting the claims."""
    joints = np.array([s["joint_error_max_rad"] for s in scores])
    tv = [s["u_tv_per_s"] for s in scores if s["u_tv_per_s"] is not None]
    tool_mm = [1000.0 * s["ee_error_max_m"] for s in scores]
    meeting = sum(bool(s["meets_claims"]) for s in scores)
    return {
        "twins": len(scores),
        "ee_error_max_mm": percentiles(tool_mm),
        "ee_error_p95_interval_mm": p95_interval(tool_mm),
        "meets_claims_count": meeting,
        "joint_error_max_rad": {j: percentiles(joints[:, k]) for k, j in enumerate(ARM_JOINTS[:ARM])},
        "u_tv_per_s": percentiles(tv) if tv else None,
        "meets_claims": meeting / len(scores),
    }


def worst(scores: Sequence[Mapping[str, Any]], count: int) -> list[int]:
    """Indices of the `count` twins with the largest tool error, worst first."""
    order = np.argsort([-s["ee_error_max_m"] for s in scores], kind="stable")
    return [int(i) for i in order[:count]]


def scenario_for(sim: Mapping[str, Any], name: str, dist: Distributions) -> dict[str, Any]:
    """A scenario file's contents (config/scenarios/ format) that runs this twin through ROS."""
    return {"description": f"{name}: twin drawn by {dist.source or 'a robustness file'}",
            "duration_s": dist.duration_s, "transient_s": dist.transient_s, "sim": dict(sim), "trajectory": {},
            "claims": dict(dist.claims)}
