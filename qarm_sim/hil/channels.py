"""The QArm's HIL channel map: the one place that says which channel carries what.

From Quanser's own QArm class (Quanser_Academic_Resources, pal/products/qarm.py, as summarised in
the package's facts): card `qarm_usb`; board-specific options j0_mode..j3_mode and gripper_mode
(0 = position, 1 = PWM) with the position-mode profile; "other" channels for joint angles, speeds,
temperatures and PWM; motor currents on analog channels. The backend (qarm_sim.hil.backend) and the
twin board (qarm_sim.hil.twin_board) both read this module, so they cannot disagree.
"""

from __future__ import annotations

from collections.abc import Sequence

from qarm_sim.specs import N_ARM, PROFILE_ACCELERATION, PROFILE_VELOCITY

CARD = "qarm_usb"
USB_IDENTIFIER = "0"
VIRTUAL_IDENTIFIER = "0@tcpip://localhost:18900?nagle='off'"  # Quanser Interactive Labs' virtual QArm

MODE_POSITION, MODE_PWM = 0, 1
MODE_OF = {"position": MODE_POSITION, "pwm": MODE_PWM}

# Writes ("other" channels): joint angle goals (rad), gripper (0..1), joint PWM duty in [-1, 1], base LED RGB.
WRITE_POSITION: tuple[int, ...] = (1000, 1001, 1002, 1003)
WRITE_GRIPPER = 1004
WRITE_PWM: tuple[int, ...] = (11000, 11001, 11002, 11003)
WRITE_LED: tuple[int, ...] = (11005, 11006, 11007)

# Reads: "other" channels for the four joints and the gripper; currents (A) on analog channels.
READ_POSITION: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
READ_SPEED: tuple[int, ...] = (3000, 3001, 3002, 3003, 3004)
READ_TEMPERATURE: tuple[int, ...] = (10000, 10001, 10002, 10003, 10004)
READ_PWM: tuple[int, ...] = (11000, 11001, 11002, 11003, 11004)
READ_CURRENT: tuple[int, ...] = (5, 6, 7, 8, 9)  # analog
READ_OTHER: tuple[int, ...] = (*READ_POSITION, *READ_SPEED, *READ_TEMPERATURE, *READ_PWM)

# Position-mode gains of the servos (double properties, one per joint); the order P, I, D is inferred.
GAIN_PROPERTIES: tuple[int, ...] = (128, 129, 130, 131, 133, 134, 135, 136, 138, 139, 140, 141)
GAIN_VALUES: tuple[float, ...] = (8.89,) * 4 + (0.012,) * 4 + (10.23,) * 4

# The gripper's write range in Quanser's class: 0.1 (open) .. 0.9 (closed).
GRIPPER_OPEN, GRIPPER_CLOSED = 0.1, 0.9


def card_options(modes: Sequence[str], gripper: str = "position") -> str:
    """The board-specific options string: each joint's mode and the position-mode profile."""
    if len(modes) != N_ARM:
        raise ValueError(f"card_options needs {N_ARM} joint modes, got {len(modes)}")
    parts = [f"j{k}_mode={MODE_OF[m]}" for k, m in enumerate(modes)] + [f"gripper_mode={MODE_OF[gripper]}"]
    for k in range(N_ARM):
        parts += [f"j{k}_profile_config=0", f"j{k}_profile_velocity={PROFILE_VELOCITY}",
                  f"j{k}_profile_acceleration={PROFILE_ACCELERATION}"]
    return ";".join(parts) + ";"


def parse_options(options: str) -> dict[str, float]:
    """The key=value pairs of an options string (the twin board reads back what the backend set)."""
    out = {}
    for item in options.split(";"):
        if item.strip():
            key, _, value = item.partition("=")
            out[key.strip()] = float(value)
    return out


def gripper_write(closed: float) -> float:
    """A gripper command 0 (open) .. 1 (closed) as the board's write value (Quanser's clip)."""
    return GRIPPER_OPEN + (GRIPPER_CLOSED - GRIPPER_OPEN) * min(max(closed, 0.0), 1.0)
