"""The arm's node parameters (their table) and the typed settings the loop and its parts read.

No rclpy: the node declares PARAMS with descriptors and keeps one SimSettings up to date;
the loop, the clock and the services read their values from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from qarm_ros.interface import LOOP_QOS_PARAM, loop_qos_problem
from qarm_ros.realtime import REALTIME_HELP
from qarm_sim.disturbance import Disturbance
from qarm_sim.specs import N_ARM, PAPER_XI
from qarm_sim.validation import finite_list

CLOCK_MODES = ("lockstep", "wall")
FAULT_ACTIONS = ("hold", "limp")  # the arm's answer to a fault (the watchdog, estop, a safety rule, the end)

PARAMS: dict[str, tuple[Any, str]] = {
    "control_rate_hz": (500.0, "joint_states rate; one control period per step"),
    "physics_rate_hz": (2000.0, "MuJoCo rate, an integer multiple of control_rate_hz"),
    "clock_mode": ("wall", "wall (paced at real_time_factor, like hardware) or lockstep (step when the "
                           "command for the last state arrives; deterministic)"),
    "real_time_factor": (1.0, "wall mode: sim seconds per wall second"),
    "lockstep_timeout_s": (10.0, "lockstep: wall seconds to wait for a command before stepping torque-off"),
    "command_timeout_s": (0.1, "sim seconds without a valid command before the torque goes off: until then the "
                               "last command is held (50 periods at 500 Hz; each held period is a late command)"),
    "fault_action": ("hold", "the arm's answer to the watchdog, the estop, a safety stop and the end of the run: "
                             "hold (every joint in position mode at its present angle, the servo holding it) or "
                             "limp (zero PWM: an arm under gravity falls)"),
    "xi": (list(PAPER_XI), "PWM scaling v_k = xi_k u_k per joint"),
    "joint_modes": (["pwm"] * N_ARM, "per joint: pwm or position"),
    "mass_scale": (1.0, "scale of every link's mass and inertia (model mismatch)"),
    "payload_mass": (0.0, "kg held at the tool point"),
    "coulomb_scale": ([1.0] * N_ARM, "per joint, scale of the model's Coulomb friction (frictionloss)"),
    "viscous_scale": ([1.0] * N_ARM, "per joint, scale of the model's viscous friction (damping)"),
    "armature_scale": ([1.0] * N_ARM, "per joint, scale of the reflected rotor inertia (armature; Quanser's DYN "
                                      "values, the elbow's 0.14 kg m^2: 2 gives the datasheet's 0.28, docs/design.md)"),
    "encoder_noise_std": (0.0, "rad, Gaussian, before 12-bit quantisation"),
    "seed": (0, "seed of the encoder noise"),
    "speed_filter_hz": (20.0, "the speed reading: low-pass (Hz) of the servo's angle difference (assumed; 0: none)"),
    "speed_delay_steps": (1, "the speed reading: control periods it lags the angles (assumed)"),
    "command_delay_steps": (0, "control periods between a command's arrival and its application"),
    "initial_pose": ([0.0] * N_ARM, "rad, pose at start and default reset pose"),
    "reset_pose": ([0.0] * N_ARM, "rad, pose the reset service puts the arm in"),
    "disturbance_amplitude": ([0.0] * N_ARM, "delta_k amplitude, units of u"),
    "disturbance_frequency": ([0.75] * N_ARM, "delta_k frequency, Hz"),
    "disturbance_phase": ([0.0] * N_ARM, "delta_k phase, rad"),
    "disturbance_enabled": ([False] * N_ARM, "delta_k on/off per joint"),
    "max_sim_time": (0.0, "pause when sim time reaches this (s); 0 runs forever"),
    "start_paused": (False, "start paused (use the pause/step services)"),
    "diagnostics_rate_hz": (50.0, "diagnostics rate, sim time"),
    "markers_rate_hz": (30.0, "robot_markers rate, sim time; 0 publishes none"),
    "markers_trail_s": (8.0, "sim seconds of reference and tool trace drawn in robot_markers"),
    "publish_clock": (True, "publish sim time on /clock; false for a second arm in the same domain (one clock)"),
    "record": (True, "start a recorder for this namespace (every run is recorded)"),
    "record_dir": ("", "recording folder; empty: runs/<UTC time>_<scenario>/"),
    "record_backpressure": (True, "lockstep: hold while the recorder is over 75 messages behind (its "
                                  "recorder_progress): none is lost to a slow recorder; false to measure the cost"),
    "recorder_nice": (10, "niceness the recorder adds to itself (0-19) once it has recorded the loop's first "
                          "message: it buffers, the loop does not"),
    "scenario": ("manual", "scenario name, recorded with the run"),
    "step_count": (1, "periods the step service advances"),
    "realtime_priority": (0, REALTIME_HELP),
    "loop_qos": LOOP_QOS_PARAM,
}
RESTART_ONLY = {
    "control_rate_hz", "physics_rate_hz", "clock_mode", "mass_scale", "payload_mass", "encoder_noise_std",
    "coulomb_scale", "viscous_scale", "armature_scale",
    "seed", "speed_filter_hz", "speed_delay_steps",
    "command_delay_steps", "initial_pose", "record", "record_dir", "recorder_nice", "scenario", "joint_modes",
    "publish_clock", "realtime_priority", "markers_rate_hz", "markers_trail_s", "loop_qos",
}


@dataclass
class SimSettings:
    """Every parameter of the arm's node but the twin's own (TwinConfig), typed; live ones change on set."""

    control_rate_hz: float
    clock_mode: str
    real_time_factor: float
    lockstep_timeout_s: float
    command_timeout_s: float
    fault_action: str
    max_sim_time: float
    start_paused: bool
    diagnostics_rate_hz: float
    markers_rate_hz: float
    markers_trail_s: float
    publish_clock: bool
    record: bool
    record_dir: str
    record_backpressure: bool
    recorder_nice: int
    scenario: str
    step_count: int
    realtime_priority: int
    reset_pose: list[float]
    loop_qos: str

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> SimSettings:
        """The settings of parameter values; ValueError with a one-line reason when one is bad."""
        problem = start_problem(p)
        if problem:
            raise ValueError(problem)
        out: dict[str, Any] = {}
        for f in fields(cls):
            kind = {"float": float, "bool": bool, "int": int, "str": str}.get(str(f.type))
            out[f.name] = kind(p[f.name]) if kind is not None else [float(v) for v in p[f.name]]
        return cls(**out)

    def update(self, p: Mapping[str, Any]) -> None:
        """Take the live values of `p` (already checked by change_problem)."""
        fresh = SimSettings.from_params({**{f.name: getattr(self, f.name) for f in fields(self)}, **p})
        for name in set(p) & {f.name for f in fields(self)} - RESTART_ONLY:
            setattr(self, name, getattr(fresh, name))

    @property
    def lockstep(self) -> bool:
        return self.clock_mode == "lockstep"

    @property
    def command_timeout_ns(self) -> int:
        return int(self.command_timeout_s * 1e9)


def start_problem(p: Mapping[str, Any]) -> str | None:
    """Why the node cannot start with these values (beyond the twin's own checks), or None."""
    if not 0 <= int(p["recorder_nice"]) <= 19:
        return f"recorder_nice must be within 0..19, got {p['recorder_nice']}"
    if p["clock_mode"] not in CLOCK_MODES:
        return f"clock_mode must be lockstep or wall, got {p['clock_mode']!r}"
    problem = loop_qos_problem(p["loop_qos"])
    if problem:
        return problem
    if p["loop_qos"] != "reliable" and p["clock_mode"] == "lockstep":
        return (f"loop_qos {p['loop_qos']} is for a wall-clock loop over a link; lockstep steps on every answer, "
                "so its streams stay reliable")
    if not float(p["markers_rate_hz"]) >= 0.0 or not float(p["markers_trail_s"]) > 0.0:
        return (f"markers_rate_hz must be >= 0 and markers_trail_s > 0, got {p['markers_rate_hz']} and "
                f"{p['markers_trail_s']}")
    return change_problem(p)


def change_problem(p: Mapping[str, Any]) -> str | None:
    """Why these values are refused (the reason names the parameter), or None."""
    for name in ("xi", "reset_pose", "disturbance_amplitude", "disturbance_frequency", "disturbance_phase"):
        if name in p:
            reason = finite_list(p[name], N_ARM, name)
            if reason:
                return reason
    if "xi" in p and any(float(v) <= 0 for v in p["xi"]):
        return f"xi must be > 0 per joint, got {list(p['xi'])}"
    for name in ("real_time_factor", "lockstep_timeout_s", "command_timeout_s"):
        if name in p and not float(p[name]) > 0.0:
            return f"{name} must be > 0, got {p[name]}"
    if "fault_action" in p and p["fault_action"] not in FAULT_ACTIONS:
        return f"fault_action must be hold or limp, got {p['fault_action']!r}"
    if "disturbance_enabled" in p and len(p["disturbance_enabled"]) != N_ARM:
        return f"disturbance_enabled needs {N_ARM} values"
    if "step_count" in p and int(p["step_count"]) < 1:
        return "step_count must be >= 1"
    try:
        Disturbance.from_params(p)
    except ValueError as exc:
        return str(exc)
    return None
