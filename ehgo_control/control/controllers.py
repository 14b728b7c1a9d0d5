"""The registry: every shipped controller behind one `step()` interface, built from flat parameter
values (no ROS).

The controller node, batch mode and the Monte-Carlo build their controllers here, from the
same `<joint>.<gain>` values a params file gives (config/ehgo_tuned.yaml and friends).
`Controller` (control.types) is the protocol a user's own controller implements to run in batch mode.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from ehgo_control.control.baselines import PidController, pid_gains_from
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.gain_files import gains_mode
from ehgo_control.control.gains import gains_from
from ehgo_control.control.kalman import KalmanTuning
from ehgo_control.control.nominal import load as nominal_load
from ehgo_control.control.observer import CASCADE_RATIO
from ehgo_control.control.tone import ToneBand
from ehgo_control.control.types import Controller
from qarm_ros.files import config_dir, config_file
from qarm_sim.specs import N_ARM

if TYPE_CHECKING:
    from qarm_sim.twin import QArmTwin, TwinConfig

MODES = ("ehgo", "no_sigma", "cascade", "model", "kalman", "pid", "computed_torque", "position")
NOMINAL_MODEL = "nominal_model.yaml"  # the identified model of mode model (scripts/identify writes it)
FAMILY_NAMES = {"ehgo": "EHGO", "cascade": "cascade ESO", "model": "model-assisted EHGO", "kalman": "Kalman filter"}
FAMILY = tuple(FAMILY_NAMES)  # the observers compared with an equally informed PID
MAIN_GAINS = "robust"  # config/robust.yaml: the best EHGO-family variant's gains (its `mode`) and the PID's


def compared() -> tuple[tuple[str, str], ...]:
    """(controller, gains) compared by run_experiment --all and scripts/robustness: the best EHGO-family
    variant of config/robust.yaml against the equally informed PID of the same file, the paper's EHGO
    with the tuner's gains (config/ehgo_robust.yaml), the hand-tuned EHGO and PID, the paper's gains, then
    the other baselines on the hand-tuned mu and S."""
    return ((gains_mode(MAIN_GAINS), MAIN_GAINS), ("pid", MAIN_GAINS), ("ehgo", "ehgo_robust"), ("ehgo", "tuned"),
            ("pid", "tuned"), ("ehgo", "paper"), ("no_sigma", "tuned"), ("computed_torque", "tuned"),
            ("position", "tuned"))


def verdict_pair(have: set[tuple[str, str]]) -> tuple[str, str] | None:
    """The (variant, gains) a verdict sets against the PID with the same gains: config/robust.yaml's variant
    where it and its PID ran, else the hand-tuned EHGO where it and the hand-tuned PID ran."""
    for pair in (compared()[0], ("ehgo", "tuned")):
        if {pair, ("pid", pair[1])} <= have:
            return pair
    return None


def display_name(controller: str) -> str:
    """A controller's name in verdicts: the family's (EHGO, Kalman filter, ...), else the mode in capitals."""
    return FAMILY_NAMES.get(controller, controller.upper())


# Mode kalman's parameters (control.kalman.KalmanTuning), per joint where a list.
_K = KalmanTuning()
KALMAN_DEFAULTS: dict[str, Any] = {
    "kalman_sigma_rate": [_K.sigma_rate] * N_ARM, "kalman_angle_std": _K.angle_std, "kalman_speed_std": _K.speed_std,
    "kalman_use_speed": _K.use_speed, "kalman_filter_hz": _K.filter_hz, "kalman_delay_steps": _K.delay_steps,
    "kalman_tone_rate": [_K.tone_rate] * N_ARM, "kalman_tone_band": [_K.band.low_hz, _K.band.high_hz],
    "kalman_tone_gate": _K.band.gate, "kalman_tone_track": _K.band.track}
# The oracle's knowledge of the twin: controller parameter -> sim parameter.
ORACLE_KEYS = {"oracle_mass_scale": "mass_scale", "oracle_payload_mass": "payload_mass", "oracle_xi": "xi",
               "oracle_coulomb_scale": "coulomb_scale", "oracle_viscous_scale": "viscous_scale",
               "oracle_armature_scale": "armature_scale",
               "oracle_disturbance_amplitude": "disturbance_amplitude",
               "oracle_disturbance_frequency": "disturbance_frequency",
               "oracle_disturbance_phase": "disturbance_phase", "oracle_disturbance_enabled": "disturbance_enabled"}


def load_factory(spec: str) -> Callable[[], Controller]:
    """A user's controller factory from "package.module:Name" or "path/to/file.py:Name".

    Name is a class or function that, called with no argument (or, when tuned, with the tuned
    parameters as keywords), returns a fresh Controller.
    """
    where, sep, name = spec.rpartition(":")
    if not sep or not where or not name:
        raise ValueError(f"controller factory {spec!r}: expected module:Name or file.py:Name")
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise ValueError(f"controller factory {spec!r}: no file {path}")
        loader = importlib.util.spec_from_file_location(path.stem, path)
        if loader is None or loader.loader is None:
            raise ValueError(f"controller factory {spec!r}: cannot load {path}")
        module = importlib.util.module_from_spec(loader)
        sys.path.insert(0, str(path.parent))
        try:
            loader.loader.exec_module(module)
        finally:
            sys.path.remove(str(path.parent))
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            raise ValueError(f"controller factory {spec!r}: {exc}") from None
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ValueError(f"controller factory {spec!r}: {where} has no callable {name!r}")
    return cast("Callable[[], Controller]", factory)


def nominal_path(name: str) -> Path:
    """The nominal model's file: config/NOMINAL_MODEL when empty, else `name` as a path, else a file of config/
    by its name (nominal_friction.yaml)."""
    return config_file(name) if name else config_dir() / NOMINAL_MODEL


def kalman_tunings(values: Mapping[str, Any], n: int) -> list[KalmanTuning]:
    """Mode kalman's tuning per joint from the flat kalman_* values (KALMAN_DEFAULTS where absent)."""
    v = {**KALMAN_DEFAULTS, **{k: values[k] for k in KALMAN_DEFAULTS if k in values}}
    rates, tones, band = list(v["kalman_sigma_rate"]), list(v["kalman_tone_rate"]), list(v["kalman_tone_band"])
    for name, per_joint in (("kalman_sigma_rate", rates), ("kalman_tone_rate", tones)):
        if len(per_joint) < n:
            raise ValueError(f"{name} needs a value per joint ({n}), got {per_joint}")
    if len(band) != 2:
        raise ValueError(f"kalman_tone_band needs [low_hz, high_hz], got {band}")
    tone_band = ToneBand(low_hz=float(band[0]), high_hz=float(band[1]), gate=float(v["kalman_tone_gate"]),
                         track=float(v["kalman_tone_track"]))
    return [KalmanTuning(sigma_rate=float(rates[k]), angle_std=float(v["kalman_angle_std"]),
                         speed_std=float(v["kalman_speed_std"]), use_speed=bool(v["kalman_use_speed"]),
                         filter_hz=float(v["kalman_filter_hz"]), delay_steps=int(v["kalman_delay_steps"]),
                         tone_rate=float(tones[k]), band=tone_band)
            for k in range(n)]


def oracle_config(values: Mapping[str, Any]) -> TwinConfig:
    """The twin the computed-torque oracle believes in, from its oracle_* values."""
    from qarm_sim.twin import TwinConfig  # MuJoCo: only the oracle needs it (0.2 s of a node's start)

    return TwinConfig.from_params({sim: values[key] for key, sim in ORACLE_KEYS.items() if key in values})


def make_controller(mode: str, values: Mapping[str, Any], oracle_twin: QArmTwin | None = None) -> Controller | None:
    """The controller `mode` with the gains in `values`; None in position mode (the servo controls).

    computed_torque reads the true state from `oracle_twin` (in batch mode, the twin being
    controlled; in the node, a model twin fed with ground_truth).
    """
    v = dict(values)
    if mode in ("ehgo", "no_sigma", "cascade", "model", "kalman"):
        with_model = mode == "model" or (mode == "kalman" and bool(v.get("kalman_nominal", False)))
        nominal = nominal_load(nominal_path(str(v.get("nominal_model", "")))) if with_model else None
        gains = gains_from(v)
        return EhgoController(gains, hold=str(v.get("observer_hold", "foh")), mode=mode,
                              cascade_ratio=float(v.get("cascade_ratio", CASCADE_RATIO)), nominal=nominal,
                              kalman=kalman_tunings(v, len(gains)) if mode == "kalman" else None)
    if mode == "pid":
        nominal = nominal_load(nominal_path(str(v.get("nominal_model", "")))) if v.get("pid_nominal") else None
        return PidController(pid_gains_from(v), use_speed=bool(v.get("pid_use_speed", False)), nominal=nominal)
    if mode == "computed_torque":
        from ehgo_control.control.computed_torque import ComputedTorque  # MuJoCo, as oracle_config
        from qarm_sim.twin import QArmTwin  # as oracle_config

        twin = oracle_twin if oracle_twin is not None else QArmTwin(oracle_config(v))
        return ComputedTorque(twin, gains_from(v), twin.config.xi, twin.config.disturbance)
    if mode == "position":
        return None
    if mode == "own":  # a user's controller; "params" (the tuner's trial) go to its factory as keywords
        return load_factory(str(v["factory"]))(**dict(v.get("params") or {}))
    raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
