"""The real arm's node parameters (qarm_hil): the twin's where they apply to a real arm, with the same
names, defaults and checks (qarm_sim.settings), and the board's and the safety rules' own. No rclpy."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from qarm_sim.hil import channels as ch
from qarm_sim.hil.board import BOARDS
from qarm_sim.hil.safety import SafetyLimits, limits_problem
from qarm_sim.settings import PARAMS as SIM_PARAMS
from qarm_sim.settings import RESTART_ONLY as SIM_RESTART_ONLY
from qarm_sim.settings import change_problem as sim_change_problem
from qarm_sim.settings import start_problem as sim_start_problem

# The twin's parameters that mean the same on a real arm (the rest are its physics, lockstep and reset).
SHARED = ("control_rate_hz", "clock_mode", "real_time_factor", "command_timeout_s", "fault_action", "xi",
          "joint_modes", "disturbance_amplitude", "disturbance_frequency", "disturbance_phase", "disturbance_enabled",
          "max_sim_time", "start_paused", "diagnostics_rate_hz", "markers_rate_hz", "markers_trail_s", "publish_clock",
          "record", "record_dir", "record_backpressure", "recorder_nice", "scenario", "realtime_priority", "loop_qos")
OWN: dict[str, tuple[Any, str]] = {
    "board": (ch.CARD, f"{ch.CARD} (Quanser's HIL SDK) or twin (the twin board: the MuJoCo twin behind the same "
                       "channels, no SDK)"),
    "board_identifier": (ch.USB_IDENTIFIER, f"{ch.USB_IDENTIFIER} for the USB arm; {ch.VIRTUAL_IDENTIFIER} for the "
                                            "virtual QArm of Quanser Interactive Labs"),
    "max_duty": (SafetyLimits.max_duty, "bound of |duty| on every joint, in (0, 1]; raise it once the arm is known"),
    "speed_limit": (SafetyLimits.speed_limit, "rad/s; a joint faster than this stops the arm (latched: rearm)"),
    "limit_margin_rad": (SafetyLimits.margin_rad, "the soft limit is Quanser's joint range less this (rad)"),
    "limit_zone_rad": (SafetyLimits.zone_rad, "width of the zone before each soft limit in which duty towards "
                                              "the limit is zeroed (rad)"),
    "allow_network_discovery": (False, "take commands from beyond this machine: start even when DDS discovery "
                                       "reaches the network (ROS_AUTOMATIC_DISCOVERY_RANGE other than LOCALHOST)"),
    "start_on_loop": (False, "publish the first state once the loop is matched (run_experiment's start); the arm "
                             "holds its angles meanwhile"),
    "supervisor": (True, "a supervisor process holds the arm if this node dies (qarm_sim/hil/supervisor.py); "
                         "false: none"),
    "supervisor_log": ("", "the supervisor's log, kept when it held the arm; empty: a file in the temporary folder, "
                           "named in this node's log"),
    "twin_params_file": ("", "board twin: a qarm_sim parameters YAML for the twin behind the board"),
    "twin_board_log": ("", "board twin: a file where the board's last writes and modes, and how far each joint "
                           "moves in the 2 s after close, are kept at close (for tests)"),
    "twin_board_read_error_s": (0.0, "board twin: the first read at or after this board time fails, as an unplugged "
                                     "cable would (for tests); 0: none"),
}
PARAMS: dict[str, tuple[Any, str]] = {**{n: SIM_PARAMS[n] for n in SHARED}, **OWN}
SAFETY = frozenset({"max_duty", "speed_limit", "limit_margin_rad", "limit_zone_rad"})  # live, checked together
RESTART_ONLY = (SIM_RESTART_ONLY & set(SHARED)) | set(OWN) - SAFETY
# SimSettings fields a real arm does not have, at the twin's defaults (never used: no lockstep, no reset).
NOT_APPLICABLE = {n: SIM_PARAMS[n][0] for n in ("lockstep_timeout_s", "step_count", "reset_pose")}
LOCAL_RANGES = ("LOCALHOST", "OFF")


@dataclass(frozen=True)
class BoardSettings:
    board: str
    identifier: str
    start_on_loop: bool
    twin_params_file: str
    twin_board_log: str
    twin_board_read_error_s: float
    supervisor: bool
    supervisor_log: str

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> BoardSettings:
        return cls(str(p["board"]), str(p["board_identifier"]), bool(p["start_on_loop"]), str(p["twin_params_file"]),
                   str(p["twin_board_log"]), float(p["twin_board_read_error_s"]), bool(p["supervisor"]),
                   str(p["supervisor_log"]))

    def twin(self) -> dict[str, Any]:
        """The twin board's make-up (qarm_sim.hil.board.twin_board_factory)."""
        return {"params_file": self.twin_params_file, "read_error_at_s": self.twin_board_read_error_s,
                "log": bool(self.twin_board_log)}


def limits_of(p: Mapping[str, Any]) -> SafetyLimits:
    return SafetyLimits(max_duty=float(p["max_duty"]), speed_limit=float(p["speed_limit"]),
                        margin_rad=float(p["limit_margin_rad"]), zone_rad=float(p["limit_zone_rad"]))


def discovery_problem(env: Mapping[str, str], allowed: bool) -> str | None:
    """Why DDS would let the lab's network command the arm (refused unless `allowed`), or None."""
    if allowed:
        return None
    rng = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper()
    local = rng in LOCAL_RANGES or (not rng and env.get("ROS_LOCALHOST_ONLY", "") == "1")
    peers = env.get("ROS_STATIC_PEERS", "").strip()
    if local and not peers:
        return None
    seen = f"ROS_AUTOMATIC_DISCOVERY_RANGE={rng or 'unset (SUBNET)'}" + (f", ROS_STATIC_PEERS={peers}" if peers else "")
    return (f"DDS discovery reaches beyond this machine ({seen}): anyone on the network could command the arm; "
            "export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, or pass -p allow_network_discovery:=true "
            "(docs/real_arm.md)")


def start_problem(p: Mapping[str, Any], env: Mapping[str, str]) -> str | None:
    """Why qarm_hil cannot start with these values, or None."""
    if p["clock_mode"] != "wall":
        return f"clock_mode must be wall on a real arm (lockstep needs the twin, qarm_sim), got {p['clock_mode']!r}"
    if float(p["real_time_factor"]) != 1.0:
        return f"real_time_factor must be 1 on a real arm, got {p['real_time_factor']}"
    if bool(p["start_paused"]):
        return "start_paused must be false: a real arm cannot be paused"
    if p["board"] not in BOARDS:
        return f"board must be one of {BOARDS}, got {p['board']!r}"
    if p["board"] != "twin" and (p["twin_params_file"] or p["twin_board_log"] or p["twin_board_read_error_s"]):
        return "twin_params_file, twin_board_log and twin_board_read_error_s are for board twin only"
    if any(m not in ("pwm", "position") for m in p["joint_modes"]) or len(p["joint_modes"]) != 4:
        return f"joint_modes needs 4 of pwm or position, got {list(p['joint_modes'])}"
    problem = sim_start_problem({**NOT_APPLICABLE, **p}) or change_problem(p)
    return problem or discovery_problem(env, bool(p["allow_network_discovery"]))


def change_problem(p: Mapping[str, Any]) -> str | None:
    """Why these values are refused (the reason names the parameter), or None."""
    problem = sim_change_problem(p)
    if problem:
        return problem
    if set(p) >= SAFETY:
        return limits_problem(float(p["max_duty"]), float(p["speed_limit"]), float(p["limit_margin_rad"]),
                              float(p["limit_zone_rad"]))
    return None
