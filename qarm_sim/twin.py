"""The QArm twin without ROS: MuJoCo physics, Dynamixel PWM/position modes, encoders.

One `step()` advances one control period T = 1 / control_rate with the command held
(zero-order hold, as the real servo bus does) over `physics_rate / control_rate`
MuJoCo substeps. The motor's back-EMF is a linear speed term, so it is given to MuJoCo
as joint damping (integrated implicitly, exact per substep); the duty term is the
actuator control. Commands never write qpos.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from qarm_sim import kinematics
from qarm_sim.disturbance import Disturbance
from qarm_sim.models import model_path
from qarm_sim.motor import MotorArray
from qarm_sim.position_mode import PositionServo
from qarm_sim.readings import NS_PER_S, Reading, StepTruth
from qarm_sim.sensors import SPEED_DELAY_STEPS, SPEED_FILTER_HZ, Encoder, ServoSpeed
from qarm_sim.specs import ARM_JOINTS, ENCODER_RESOLUTION, N_ARM, PAPER_XI

Vec = NDArray[np.float64]
MODES = ("pwm", "position")


# The sim parameters a twin is made of (TwinConfig.from_params): scalars with their kind, per-joint lists, the
# modes and the disturbance's; every other sim parameter (clock_mode, record, ...) is the node's, not the twin's.
SCALAR_PARAMS: dict[str, type] = {
    "control_rate_hz": float, "physics_rate_hz": float, "mass_scale": float, "payload_mass": float,
    "encoder_noise_std": float, "seed": int, "command_delay_steps": int, "speed_filter_hz": float,
    "speed_delay_steps": int}
LIST_PARAMS = ("xi", "initial_pose", "coulomb_scale", "viscous_scale", "armature_scale")
DISTURBANCE_PARAMS = tuple(f"disturbance_{f}" for f in ("amplitude", "frequency", "phase", "enabled"))
TWIN_PARAMS = frozenset({*SCALAR_PARAMS, *LIST_PARAMS, "joint_modes", *DISTURBANCE_PARAMS})


@dataclass
class TwinConfig:
    """Everything that makes one twin differ from another. Validated on construction."""

    control_rate_hz: float = 500.0
    physics_rate_hz: float = 2000.0
    xi: list[float] = field(default_factory=lambda: list(PAPER_XI))
    modes: list[str] = field(default_factory=lambda: ["pwm"] * N_ARM)
    mass_scale: float = 1.0
    payload_mass: float = 0.0
    coulomb_scale: list[float] = field(default_factory=lambda: [1.0] * N_ARM)  # x the MJCF's frictionloss
    viscous_scale: list[float] = field(default_factory=lambda: [1.0] * N_ARM)  # x the MJCF's damping
    armature_scale: list[float] = field(default_factory=lambda: [1.0] * N_ARM)  # x the MJCF's armature (DYN)
    encoder_noise_std: float = 0.0
    encoder_resolution: float = ENCODER_RESOLUTION  # rad per count; 0 reads the exact angle
    speed_filter_hz: float = SPEED_FILTER_HZ  # the speed reading's assumed form (sensors.ServoSpeed, docs/design.md)
    speed_delay_steps: int = SPEED_DELAY_STEPS  # periods the speed reading lags the angle
    seed: int = 0
    command_delay_steps: int = 0
    initial_pose: list[float] = field(default_factory=lambda: [0.0] * N_ARM)
    disturbance: Disturbance = field(default_factory=Disturbance)

    def __post_init__(self) -> None:
        if self.control_rate_hz <= 0.0:
            raise ValueError(f"control_rate_hz must be > 0, got {self.control_rate_hz}")
        ratio = self.physics_rate_hz / self.control_rate_hz
        if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"physics_rate_hz ({self.physics_rate_hz}) must be an integer multiple of "
                f"control_rate_hz ({self.control_rate_hz})"
            )
        period_ns = NS_PER_S / self.control_rate_hz
        if abs(period_ns - round(period_ns)) > 1e-6:
            raise ValueError(f"control_rate_hz ({self.control_rate_hz}) must give a whole number of nanoseconds")
        for name in ("xi", "modes", "initial_pose", "coulomb_scale", "viscous_scale", "armature_scale"):
            if len(getattr(self, name)) != N_ARM:
                raise ValueError(f"{name} needs {N_ARM} values, got {len(getattr(self, name))}")
        for name in ("coulomb_scale", "viscous_scale"):
            if not all(math.isfinite(float(v)) and float(v) >= 0.0 for v in getattr(self, name)):
                raise ValueError(f"{name} must be finite and >= 0 per joint, got {getattr(self, name)}")
        if not all(math.isfinite(float(v)) and float(v) > 0.0 for v in self.armature_scale):
            raise ValueError(f"armature_scale must be finite and > 0 per joint, got {self.armature_scale}")
        if any(x <= 0.0 for x in self.xi):
            raise ValueError(f"xi must be > 0 for every joint, got {self.xi}")
        bad = [m for m in self.modes if m not in MODES]
        if bad:
            raise ValueError(f"modes must be one of {MODES}, got {bad}")
        if self.mass_scale <= 0.0 or self.payload_mass < 0.0 or self.encoder_noise_std < 0.0:
            raise ValueError("mass_scale must be > 0, payload_mass and encoder_noise_std >= 0")
        if not (math.isfinite(self.speed_filter_hz) and self.speed_filter_hz >= 0.0):
            raise ValueError(f"speed_filter_hz must be finite and >= 0, got {self.speed_filter_hz}")
        for name in ("command_delay_steps", "speed_delay_steps"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> TwinConfig:
        """A config from the sim node's parameter names (config/qarm_sim.yaml, a scenario's `sim:`).

        Names that are absent keep their defaults; names that are not the twin's are ignored.
        """
        out: dict[str, Any] = {}
        for name, kind in SCALAR_PARAMS.items():
            if name in p:
                out[name] = kind(p[name])
        for name in LIST_PARAMS:
            if name in p:
                out[name] = [float(v) for v in p[name]]
        if "joint_modes" in p:
            out["modes"] = [str(v) for v in p["joint_modes"]]
        if any(name in p for name in DISTURBANCE_PARAMS):
            out["disturbance"] = Disturbance.from_params(p)
        return cls(**out)

    @property
    def substeps(self) -> int:
        return round(self.physics_rate_hz / self.control_rate_hz)

    @property
    def period_ns(self) -> int:
        return round(NS_PER_S / self.control_rate_hz)


class QArmTwin:
    """MuJoCo QArm with the QArm's actuator and sensor interfaces: the arm loop's first backend
    (qarm_sim.loop.ArmBackend), in sim time."""

    kind = "twin"
    has_ground_truth = True
    pausable = True

    def __init__(self, config: TwinConfig | None = None, xml_path: Path | None = None) -> None:
        self.config = config or TwinConfig()
        self.xml_path = xml_path or model_path()
        self.model = mujoco.MjModel.from_xml_path(str(self.xml_path))
        self.model.opt.timestep = 1.0 / self.config.physics_rate_hz
        self.motors = MotorArray.from_specs()
        self._joint_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ARM_JOINTS]
        self.dofs = np.array([self.model.jnt_dofadr[j] for j in self._joint_ids])
        self.viscous = self.model.dof_damping[self.dofs] * np.asarray(self.config.viscous_scale, dtype=float)
        self.model.dof_damping[self.dofs] = self.viscous + self.motors.back_emf
        self.model.dof_frictionloss[self.dofs] *= np.asarray(self.config.coulomb_scale, dtype=float)
        self.model.dof_armature[self.dofs] *= np.asarray(self.config.armature_scale, dtype=float)
        self._apply_mass_changes()
        self.data = mujoco.MjData(self.model)
        self.encoder = Encoder(self.config.encoder_noise_std, self.config.seed, self.config.encoder_resolution)
        self.servo = PositionServo(N_ARM)
        self.xi = np.asarray(self.config.xi, dtype=float)
        self.position_mask = np.array([m == "position" for m in self.config.modes])
        self.any_position = bool(self.position_mask.any())
        self.period_s = self.config.period_ns / NS_PER_S
        self.speed = ServoSpeed(N_ARM, self.period_s, self.config.speed_filter_hz, self.config.speed_delay_steps,
                                self.config.encoder_resolution, self.config.encoder_noise_std, self.config.seed)
        self.reset(np.asarray(self.config.initial_pose, dtype=float))

    def _apply_mass_changes(self) -> None:
        m = self.model
        for name in ("link1", "link2", "link3", "link4"):
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            m.body_mass[b] *= self.config.mass_scale
            m.body_inertia[b] *= self.config.mass_scale
        if self.config.payload_mass > 0.0:
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
            radius = 0.02  # a compact 2 cm sphere held at the tool point
            m.body_mass[b] = self.config.payload_mass
            m.body_inertia[b] = 0.4 * self.config.payload_mass * radius**2

    # -- state ---------------------------------------------------------------------------
    def reset(self, pose: Vec | None = None) -> None:
        """Put the arm at rest at `pose` (default home), time 0, commands cleared."""
        mujoco.mj_resetData(self.model, self.data)
        if pose is not None:
            self.data.qpos[self.dofs] = pose
        mujoco.mj_forward(self.model, self.data)
        self.time_ns = 0
        self._reading = None
        self.u = np.zeros(N_ARM)
        self._pending: deque[Vec] = deque([np.zeros(N_ARM)] * self.config.command_delay_steps)
        self.servo.reset(self.q)
        self.speed.reset(self.q)
        self.torque_enabled, self.holding = True, False

    def set_state(self, q: Vec, qd: Vec) -> None:
        """Put the model in a given state (for model-based oracles; the sim never does this)."""
        self.data.qpos[self.dofs] = q
        self.data.qvel[self.dofs] = qd
        mujoco.mj_forward(self.model, self.data)
        self._reading = None

    @property
    def modes(self) -> list[str]:
        return self.config.modes

    @property
    def control_rate_hz(self) -> float:
        return self.config.control_rate_hz

    @property
    def q(self) -> Vec:
        return self.data.qpos[self.dofs].copy()

    @property
    def qd(self) -> Vec:
        return self.data.qvel[self.dofs].copy()

    @property
    def time(self) -> float:
        return self.time_ns / NS_PER_S

    def tool_position(self) -> Vec:
        """The tool point now, FK of the joint angles (Quanser's formula, the MJCF's tool site). MuJoCo's
        site position after mj_step is the one of the last substep's start, half a millisecond late."""
        return kinematics.forward(self.data.qpos[self.dofs])

    def mass_matrix(self) -> Vec:
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self.dofs, self.dofs)]

    def measure(self) -> Reading:
        """What the arm reports for the state now: drawn once per state, so that a state published again (a
        lockstep state nobody answered) carries the same noisy angles and the noise stream does not advance."""
        if self._reading is None:
            self._reading = Reading(self.read_encoders(self.q), self.speed_reading(),
                                    self.motors.current(self._last_duty, self.qd))
        return self._reading

    def speed_reading(self) -> Vec:
        """What the servos report as their speed now (sensors.ServoSpeed), rad/s."""
        return self.speed.value.copy()

    def read_encoders(self, q: Vec) -> Vec:
        """What the encoders report for true angles q (quantised, with the configured noise)."""
        return self.encoder.read(q)

    # -- commands ------------------------------------------------------------------------
    def set_u(self, u: Vec) -> None:
        """PWM-mode control signal u_k (the paper's units); the duty is v_k = xi_k u_k."""
        self.u = np.asarray(u, dtype=float).copy()
        self.torque_enabled, self.holding = True, False

    def set_position_goal(self, goal: Vec) -> None:
        """Goals of the position-mode joints; held PWM joints keep their held angles until an effort command."""
        goal = np.asarray(goal, dtype=float)
        keep = self.holding and not self.position_mask.all()
        self.servo.set_goal(np.where(self.position_mask, goal, self.servo.goal) if keep else goal)
        self.torque_enabled, self.holding = not keep, keep

    def torque_off(self) -> None:
        """The safe state until a valid command, by `fault_action`: hold (every joint in position mode at its
        present angle, the servo holding it) or limp (zero duty)."""
        self.u = np.zeros(N_ARM)
        self.torque_enabled, self.holding = False, self.fault_action == "hold"
        self.servo.reset(self.q)

    def pwm_off(self) -> None:
        """The watchdog's answer beside position-mode joints: hold as torque_off, or zero u on the PWM joints."""
        if self.fault_action == "hold":
            self.torque_off()
        self.u = np.zeros(N_ARM)

    fault_action = "hold"  # qarm_sim.settings.FAULT_ACTIONS; the node sets it
    holding = False  # after a fault with fault_action hold: every joint held in position mode
    _last_duty: Vec = np.zeros(N_ARM)
    _reading: Reading | None = None  # measure()'s, for the state now; None once the state changes

    def set_gripper(self, closed: float) -> None:
        """The gripper moves in the arm loop's emulation (qarm_sim.loop), not in MuJoCo."""

    def set_led(self, rgb: list[float]) -> None:
        """The LED has no physics."""

    def take_fault(self) -> str | None:
        """A twin has no faults of its own."""

    def idle(self) -> None:
        """Sim time does not pass before the first state."""

    def close(self) -> None:
        """Nothing to release."""

    def delay_command(self, u: Vec) -> Vec:
        """The command the servos apply this period: u, or the one sent command_delay_steps ago."""
        if not self.config.command_delay_steps:
            return u
        self._pending.append(u.copy())
        return self._pending.popleft()

    def end_period(self, duty: Vec, periods: int = 1) -> None:
        """Book-keeping once MuJoCo has stepped `periods` control periods, the last with `duty` applied."""
        self.time_ns += periods * self.config.period_ns
        self._last_duty = duty
        self._reading = None
        self.speed.update(self.data.qpos[self.dofs], periods)

    def step(self) -> StepTruth:
        """Advance one control period; return the ground truth at its end."""
        cfg = self.config
        period = self.period_s
        u = self.delay_command(self.u)
        data, dofs, motors = self.data, self.dofs, self.motors
        q0, qd0 = data.qpos[dofs], data.qvel[dofs]
        delta = cfg.disturbance(self.time)
        if self.torque_enabled:
            duty = self.xi * u
            if self.any_position:
                servo = self.servo.duty(q0, qd0, period)
                duty = np.where(self.position_mask, servo, duty)
            duty = duty + self.xi * delta
        elif self.holding:
            duty = self.servo.duty(q0, qd0, period)
        else:
            self.servo.reset(q0)
            duty = np.zeros(N_ARM)
        duty, clipped, torque = motors.drive(duty)
        data.ctrl[:] = torque
        mujoco.mj_step(self.model, data, cfg.substeps)
        self.end_period(duty)
        q1, qd1 = data.qpos[dofs], data.qvel[dofs]
        return StepTruth(stamp_ns=self.time_ns, position=q1, velocity=qd1, acceleration=(qd1 - qd0) / period,
                         torque=torque - motors.back_emf * (q1 - q0) / period, duty=duty, duty_clipped=clipped,
                         disturbance=delta, current=motors.current(duty, qd1))

    # -- model facts for controller design -------------------------------------------------
    def input_gain(self, pose: Vec) -> Vec:
        """d(qdd_k)/d(u_k) at rest at `pose`: (M^-1)_kk * n tau_stall * xi_k.

        The paper's mu_k (M_o = diag(mu)) is the inverse of this gain.
        """
        saved = self.data.qpos.copy(), self.data.qvel.copy()
        self.data.qpos[self.dofs] = pose
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        minv = np.linalg.inv(self.mass_matrix())
        self.data.qpos[:], self.data.qvel[:] = saved
        mujoco.mj_forward(self.model, self.data)
        return np.diag(minv) * self.motors.torque_per_duty * self.xi

    def gravity_torque(self, pose: Vec) -> Vec:
        """Joint torques that hold `pose` against gravity (MuJoCo's bias force at rest)."""
        data = mujoco.MjData(self.model)
        data.qpos[self.dofs] = pose
        mujoco.mj_forward(self.model, data)
        return data.qfrc_bias[self.dofs].copy()
