"""Per-joint gain parameters of the controller nodes: `<joint>.<gain>` (e.g. base_joint.alpha1)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ehgo_control.gains import GAIN_NAMES, GainError, JointGains
from qarm_sim.specs import ARM_JOINTS
from qarm_sim.validation import yaml_mapping

# Derived defaults (config/ehgo_tuned.yaml documents them); a params file overrides.
DEFAULT_MU = (0.3822, 0.4858, 0.2167, 0.0504)


def default_gain_params() -> dict[str, tuple[Any, str]]:
    out: dict[str, tuple[Any, str]] = {}
    for k, joint in enumerate(ARM_JOINTS):
        defaults = {"alpha1": 30.0, "alpha2": 30.0, "epsilon": 1.0 / 150.0, "gamma1": 3.0, "gamma2": 3.0,
                    "gamma3": 1.0, "mu": DEFAULT_MU[k], "saturation": (15.0, 15.0, 7.0, 4.0)[k]}
        for name in GAIN_NAMES:
            out[f"{joint}.{name}"] = (defaults[name], f"{name} of {joint} (eqs. 11, 16-19)")
    return out


PID_NAMES = ("pid_kp", "pid_ki", "pid_kd", "pid_filter_rad_s")


def default_pid_params() -> dict[str, tuple[Any, str]]:
    """PID baseline tuned to the EHGO's bandwidth (see config/ehgo_tuned.yaml and baselines.py)."""
    from ehgo_control.baselines import PidGains

    ref = PidGains.for_bandwidth(30.0, 150.0, 1.0, 1.0)
    out: dict[str, tuple[Any, str]] = {}
    for joint in ARM_JOINTS:
        for name in PID_NAMES:
            out[f"{joint}.{name}"] = (float(getattr(ref, name[4:])), f"PID baseline {name[4:]} of {joint}")
    return out


def pid_gains_from(values: dict[str, Any]) -> list[Any]:
    """PID gains per joint; mu and saturation are shared with the EHGO's."""
    from ehgo_control.baselines import PidGains

    out = []
    for joint in ARM_JOINTS:
        try:
            kp, ki, kd, filt = (float(values[f"{joint}.{n}"]) for n in PID_NAMES)
            g = PidGains(kp, ki, kd, filt, mu=float(values[f"{joint}.mu"]),
                         saturation=float(values[f"{joint}.saturation"]))
        except (TypeError, ValueError) as exc:
            raise GainError(f"{joint}: PID gains must be numbers ({exc})") from None
        out.append(g.validated(joint))
    return out


def default_gains() -> list[JointGains]:
    """Every joint's gains at their defaults (those of config/ehgo_tuned.yaml)."""
    return gains_from({k: v for k, (v, _d) in default_gain_params().items()})


def gains_from(values: dict[str, Any]) -> list[JointGains]:
    """Build and validate every joint's gains from flat `<joint>.<gain>` values."""
    result = []
    for joint in ARM_JOINTS:
        result.append(JointGains.from_mapping(joint, {g: values[f"{joint}.{g}"] for g in GAIN_NAMES}))
    return result


def changed_joints(values: dict[str, Any], names: list[str]) -> dict[int, JointGains]:
    """Validated new gains for each joint that a parameter change touches."""
    out: dict[int, JointGains] = {}
    for k, joint in enumerate(ARM_JOINTS):
        changed = tuple(n.split(".", 1)[1] for n in names if n.startswith(f"{joint}."))
        if changed:
            out[k] = JointGains.from_mapping(joint, {g: values[f"{joint}.{g}"] for g in GAIN_NAMES}, changed)
    return out


GAINS_FILES = {"paper": "ehgo_paper.yaml", "tuned": "ehgo_tuned.yaml", "robust": "robust.yaml"}


def gains_path(gains: str) -> Path:
    """config/<file> for a named gain set (paper, tuned), else `gains` as a path to a params file."""
    from ehgo_control.scenarios import config_dir

    if gains in GAINS_FILES:
        return config_dir() / GAINS_FILES[gains]
    path = Path(gains)
    if not path.is_file():
        raise GainError(f"gains {gains!r}: neither {' nor '.join(GAINS_FILES)} nor a file")
    return path


def params_file_values(path: Path, node: str) -> dict[str, Any]:
    """The ros__parameters a ROS 2 params file gives the node named `node` (any namespace, `/**/` too)."""
    data = yaml_mapping(path, GainError, "node names to ros__parameters")
    out: dict[str, Any] = {}
    for key, value in data.items():
        if str(key).rstrip("/").split("/")[-1] == node:
            params = value.get("ros__parameters", {}) if isinstance(value, dict) else None
            if not isinstance(params, dict):
                raise GainError(f"{path}: {key}: ros__parameters must be a mapping")
            out.update(params)
    return out


def controller_values(gains: str) -> dict[str, Any]:
    """Every gain value the controller node would hold with the gain set `gains` (defaults + file)."""
    values: dict[str, Any] = {"observer_hold": "foh"}
    values.update({k: v for k, (v, _d) in default_gain_params().items()})
    values.update({k: v for k, (v, _d) in default_pid_params().items()})
    values.update(params_file_values(gains_path(gains), "ehgo_controller"))
    return values


__all__ = ["GAINS_FILES", "GainError", "changed_joints", "controller_values", "default_gain_params",
           "default_pid_params", "gains_from", "gains_path", "params_file_values", "pid_gains_from"]
