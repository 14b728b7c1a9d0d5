"""Scenario files (config/scenarios/<name>.yaml): what differs between experiments."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from qarm_ros.files import yaml_mapping
from qarm_sim.specs import ENCODER_RESOLUTION

KEYS = {"description", "duration_s", "transient_s", "sim", "trajectory", "controller", "claims"}


class ScenarioError(ValueError):
    """A scenario that cannot be used; names the file and the key."""


@dataclass
class Scenario:
    name: str
    description: str = ""
    duration_s: float = 16.0
    transient_s: float = 2.0
    sim: dict[str, Any] = field(default_factory=dict)
    trajectory: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)
    claims: dict[str, float] = field(default_factory=dict)


def config_dir() -> Path:
    """The repo's config/ when run from a checkout, else the installed share/qarm_ehgo/config."""
    here = Path(__file__).resolve().parents[1] / "config"
    if here.is_dir():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("qarm_ehgo")) / "config"
    except Exception:
        import sys

        return Path(sys.prefix) / "share" / "qarm_ehgo" / "config"


def with_encoder_noise(sim: Mapping[str, Any], counts: float) -> dict[str, Any]:
    """A scenario's sim parameters with Gaussian encoder noise of `counts` (std, in encoder counts, before
    the 12-bit quantisation) in place of its own: the noise study's points, a training file's `noisy` entries."""
    return {**sim, "encoder_noise_std": counts * ENCODER_RESOLUTION}


def available() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))


def load(name_or_path: str) -> Scenario:
    path = Path(name_or_path)
    if not path.suffix:
        path = config_dir() / "scenarios" / f"{name_or_path}.yaml"
    if not path.is_file():
        raise ScenarioError(f"unknown scenario {name_or_path!r}; available: {', '.join(available())}")
    data = yaml_mapping(path, ScenarioError, str(sorted(KEYS)), known=KEYS)
    for key in ("sim", "trajectory", "controller", "claims"):
        if not isinstance(data.get(key, {}) or {}, dict):
            raise ScenarioError(f"{path}: '{key}' must be a mapping")
    try:
        return Scenario(
            name=path.stem, description=str(data.get("description", "")),
            duration_s=float(data.get("duration_s", 16.0)), transient_s=float(data.get("transient_s", 2.0)),
            sim=dict(data.get("sim") or {}), trajectory=dict(data.get("trajectory") or {}),
            controller=dict(data.get("controller") or {}),
            claims={k: float(v) for k, v in (data.get("claims") or {}).items()},
        )
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{path}: {exc}") from None
