"""The `ehgo_controller` node's parameters: their table (defaults, descriptions), and the checks a
change must pass before the node takes it (the gains' own checks are the controllers')."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ehgo_control.control.baselines import PID_NAMES, default_pid_values
from ehgo_control.control.controllers import KALMAN_DEFAULTS, MODES, ORACLE_KEYS, kalman_tunings
from ehgo_control.control.gains import GAIN_NAMES, changed_joints, default_values
from ehgo_control.control.observer import CASCADE_RATIO, HOLDS
from qarm_ros.interface import ARM_JOINTS, LOOP_QOS_PARAM, loop_qos_problem
from qarm_ros.realtime import REALTIME_HELP
from qarm_sim.specs import N_ARM, PAPER_XI


def default_gain_params() -> dict[str, tuple[Any, str]]:
    """`<joint>.<gain>` of the EHGO with its default and description."""
    defaults = default_values()
    return {f"{j}.{g}": (defaults[f"{j}.{g}"], f"{g} of {j} (eqs. 11, 16-19)") for j in ARM_JOINTS for g in GAIN_NAMES}


def default_pid_params() -> dict[str, tuple[Any, str]]:
    """`<joint>.pid_*`: the PID baseline tuned to the EHGO's bandwidth (see baselines.py)."""
    defaults = default_pid_values()
    return {f"{j}.{n}": (defaults[f"{j}.{n}"], f"PID baseline {n[4:]} of {j}") for j in ARM_JOINTS for n in PID_NAMES}


def _oracle_params() -> dict[str, tuple[Any, str]]:
    """computed_torque: what the oracle knows of the twin (its sim parameters, named oracle_*)."""
    defaults = {"mass_scale": 1.0, "payload_mass": 0.0, "xi": list(PAPER_XI), "coulomb_scale": [1.0] * N_ARM,
                "viscous_scale": [1.0] * N_ARM, "armature_scale": [1.0] * N_ARM, "disturbance_amplitude": [0.0] * N_ARM,
                "disturbance_frequency": [0.75] * N_ARM, "disturbance_phase": [0.0] * N_ARM,
                "disturbance_enabled": [False] * N_ARM}
    return {key: (defaults[sim], "computed_torque: the known disturbance" if sim.startswith("disturbance")
                  else f"computed_torque: the twin's {sim}") for key, sim in ORACLE_KEYS.items()}


PARAMS: dict[str, tuple[Any, str]] = {
    "mode": ("ehgo", "ehgo (eqs. 11, 16-19); cascade (eq. 11 on a two-level cascade ESO, Lakomy & Madonski "
                     "2021, against noise); model (the model-assisted EHGO on nominal_model, Freidovich & "
                     "Khalil 2008); kalman (eq. 11 on a steady-state Kalman filter of the same extended "
                     "model that fuses the speed reading, kalman_*); baselines: no_sigma (sigma_hat = 0 in "
                     "eq. 11), pid, "
                     "computed_torque (oracle: exact model and true state from ground_truth), position "
                     "(Dynamixel position mode: publishes joint_position_cmd)"),
    "observer_hold": ("foh", "y between samples in the exact discretisation: foh (linear) or zoh (held)"),
    "cascade_ratio": (CASCADE_RATIO, "mode cascade: level 2's bandwidth over level 1's (level 1 is the EHGO of "
                                     "each joint's epsilon and gammas), > 0"),
    "nominal_model": ("", "mode model (kalman with kalman_nominal, pid with pid_nominal): the identified nominal "
                          "model's YAML (scripts/identify), a path or a file of config/ by its name; empty: "
                          "config/nominal_model.yaml"),
    "kalman_sigma_rate": (KALMAN_DEFAULTS["kalman_sigma_rate"], "mode kalman, per joint: how fast sigma may "
                          "wander (its random walk's intensity, rad/s^3 per sqrt(Hz)), > 0: higher is faster and "
                          "noisier"),
    "kalman_angle_std": (KALMAN_DEFAULTS["kalman_angle_std"], "mode kalman: the angle's noise beyond the "
                         "12-bit quantisation (rad), >= 0"),
    "kalman_speed_std": (KALMAN_DEFAULTS["kalman_speed_std"], "mode kalman: the speed reading's noise beyond "
                         "its 0.229 rev/min steps (rad/s), >= 0"),
    "kalman_use_speed": (KALMAN_DEFAULTS["kalman_use_speed"], "mode kalman: fuse the speed reading "
                         "(joint_states velocity); false: the angle alone"),
    "kalman_filter_hz": (KALMAN_DEFAULTS["kalman_filter_hz"], "mode kalman: the speed reading's assumed "
                         "low-pass (Hz, 0: none), as the twin's speed_filter_hz"),
    "kalman_delay_steps": (KALMAN_DEFAULTS["kalman_delay_steps"], "mode kalman: periods the speed reading is "
                           "assumed to lag the angle (0..50), as the twin's speed_delay_steps"),
    "kalman_tone_rate": (KALMAN_DEFAULTS["kalman_tone_rate"], "mode kalman, per joint: the internal model of a "
                         "sinusoidal disturbance, how fast its amplitude may wander (rad/s^4 per sqrt(Hz)), >= 0; "
                         "0: none (its frequency is estimated online within kalman_tone_band)"),
    "kalman_tone_band": (KALMAN_DEFAULTS["kalman_tone_band"], "mode kalman: [low_hz, high_hz], where the "
                         "disturbance's frequency is looked for, 0 < low_hz < high_hz"),
    "kalman_tone_gate": (KALMAN_DEFAULTS["kalman_tone_gate"], "mode kalman: the tone's detection test, the "
                         "periodogram peak's power over the band's median at which the internal model is "
                         "switched in (out again below half of it), 0..1e6; <= 1: always in"),
    "kalman_tone_track": (KALMAN_DEFAULTS["kalman_tone_track"], "mode kalman: while a gated tone is in, its "
                          "frequency is looked for within this many natural resolutions (1 / the periodogram's "
                          "window) of the last estimate, 0..100; 0: over the whole band"),
    "kalman_nominal": (False, "mode kalman: nominal_model in the filter's model and the law, as mode model (its "
                              "friction, where the file has it, at the reference's speed)"),
    "pid_use_speed": (False, "mode pid: the derivative term on the speed reading (through pid_filter_rad_s) "
                             "in place of the angles' difference, as informed as mode kalman"),
    "pid_nominal": (False, "mode pid: nominal_model's gravity as feed-forward (and its mu), as informed as "
                           "mode model"),
    "wait_for_reference": (False, "always defer a sample until a reference covering its stamp arrives; the "
                                  "controller also does so whenever it learns that the sim runs in lockstep"),
    "reference_wait_s": (0.5, "wall seconds to wait for the reference before holding"),
    "diagnostics_rate_hz": (10.0, "rate (in sample time) of controller_status"),
    "publish_sigma_true": (True, "on the twin, publish sigma_true from ground_truth next to sigma_hat "
                                 "(display only; nothing is published where ground_truth is absent)"),
    "realtime_priority": (0, REALTIME_HELP),
    "loop_qos": LOOP_QOS_PARAM,
    **default_gain_params(),
    **default_pid_params(),
    **_oracle_params(),
}
READ_ONLY = ("mode", "observer_hold", "cascade_ratio", "nominal_model", *KALMAN_DEFAULTS, "kalman_nominal",
             "pid_use_speed", "pid_nominal", "realtime_priority", "publish_sigma_true", "loop_qos")


def start_problem(values: Mapping[str, Any]) -> str | None:
    """Why the node cannot start with these values, or None."""
    if values["mode"] not in MODES:
        return f"mode must be one of {MODES}, got {values['mode']!r}"
    if values["observer_hold"] not in HOLDS:
        return f"observer_hold must be one of {HOLDS}"
    if not float(values["cascade_ratio"]) > 0.0:
        return f"cascade_ratio must be > 0, got {values['cascade_ratio']}"
    try:
        kalman_tunings(values, N_ARM)
    except ValueError as exc:
        return str(exc)
    return loop_qos_problem(values["loop_qos"])


def change_problem(values: Mapping[str, Any], names: Sequence[str]) -> str | None:
    """Why a change to `names`, giving `values`, is refused (the EHGO's gains are checked in every
    mode: mu and S are shared by all the controllers), or None."""
    if float(values["reference_wait_s"]) < 0.0:
        return "reference_wait_s must be >= 0"
    if not float(values["diagnostics_rate_hz"]) > 0.0:
        return "diagnostics_rate_hz must be > 0"
    try:
        changed_joints(values, names)
    except ValueError as exc:
        return str(exc)
    return None
