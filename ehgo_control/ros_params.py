"""Per-joint gain parameters of the controller nodes: `<joint>.<gain>` (e.g. base_joint.alpha1)."""

from __future__ import annotations

from typing import Any

from ehgo_control.gains import GAIN_NAMES, GainError, JointGains
from qarm_sim.specs import ARM_JOINTS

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
            g = PidGains(*(float(values[f"{joint}.{n}"]) for n in PID_NAMES), mu=float(values[f"{joint}.mu"]),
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


__all__ = ["GainError", "changed_joints", "default_gain_params", "default_pid_params", "gains_from", "pid_gains_from"]
