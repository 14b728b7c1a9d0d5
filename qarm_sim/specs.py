"""QArm hardware facts used by the twin, with their sources.

Source keys (see README, "Sources"): UM = QArm user manual v2.1, FK/IK = Quanser's
kinematics notes, DP = dynamic-parameter table, DYN = Quanser's Simulink dynamic
model, DXL = ROBOTIS e-manual (XM540-W270, XM430-W350), AG = QArm application guide.
Joint order everywhere: base, shoulder, elbow ("arm" in Quanser's names), wrist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Quanser's joint names (ROS 2 driver qarm_hardware) are part of the wire interface.
from qarm_ros.interface import ARM_JOINTS as ARM_JOINTS
from qarm_ros.interface import GRIPPER_JOINT as GRIPPER_JOINT

N_ARM = len(ARM_JOINTS)

# Link lengths in m (FK, HAL).
L1, L2, L3, L4, L5 = 0.14, 0.35, 0.05, 0.25, 0.15
LAMBDA1 = L1
LAMBDA2 = math.hypot(L2, L3)
LAMBDA3 = L4 + L5
BETA = math.atan2(L3, L2)
# DH angle = measured angle + offset (FK): t = phi + [0, beta - pi/2, -beta, 0].
DH_OFFSET: tuple[float, ...] = (0.0, BETA - math.pi / 2, -BETA, 0.0)

# Joint ranges in rad (UM): base +-170, shoulder +-85, elbow -95..+75, wrist +-160 deg.
JOINT_LOWER: tuple[float, ...] = tuple(math.radians(d) for d in (-170.0, -85.0, -95.0, -160.0))
JOINT_UPPER: tuple[float, ...] = tuple(math.radians(d) for d in (170.0, 85.0, 75.0, 160.0))

# Position-mode profile of the Dynamixel internal controller (UM).
PROFILE_VELOCITY = 1.5708  # rad/s
PROFILE_ACCELERATION = 1.0472  # rad/s^2

# Encoders: 12-bit magnetic, 4096 counts per revolution (UM).
ENCODER_COUNTS = 4096
ENCODER_RESOLUTION = 2.0 * math.pi / ENCODER_COUNTS
# Dynamixel present-velocity unit: 0.229 rev/min (DXL control table).
VELOCITY_UNIT = 0.229 * 2.0 * math.pi / 60.0

CONTROL_RATE_HZ = 500.0  # AG table 1, PAL default frequency.
SUPPLY_VOLTAGE = 12.0  # V, full duty cycle (UM).


@dataclass(frozen=True)
class MotorSpec:
    """One Dynamixel servo at 12 V, at its output shaft (DXL)."""

    model: str
    stall_torque: float  # N m at duty 1
    no_load_speed: float  # rad/s at duty 1
    stall_current: float  # A at duty 1

    @property
    def back_emf(self) -> float:
        """Torque lost per rad/s of speed, N m s/rad (the torque-speed line's slope)."""
        return self.stall_torque / self.no_load_speed


def _rpm(value: float) -> float:
    return value * 2.0 * math.pi / 60.0


XM540_W270 = MotorSpec("XM540-W270-R", stall_torque=10.6, no_load_speed=_rpm(30.0), stall_current=4.4)
XM430_W350 = MotorSpec("XM430-W350-R", stall_torque=4.1, no_load_speed=_rpm(46.0), stall_current=2.3)

# Per joint: motor model and how many drive it (UM: two XM540 on the shoulder).
JOINT_MOTORS: tuple[MotorSpec, ...] = (XM540_W270, XM540_W270, XM540_W270, XM430_W350)
JOINT_MOTOR_COUNT: tuple[int, ...] = (1, 2, 1, 1)

# The paper's PWM scaling v_k = xi_k u_k (section III-A); the wrist is not given.
PAPER_XI: tuple[float, ...] = (0.085, 0.065, 0.075, 0.1)
