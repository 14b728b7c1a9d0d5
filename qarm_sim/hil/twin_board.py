"""A twin of Quanser's `qarm_usb` HIL board: the parts of `quanser.hardware.HIL` that QArm code uses,
with the MuJoCo twin (qarm_sim.twin) behind the channels, stepped at the board's clock.

A script written against Quanser's HIL API runs on it by changing its imports to
`from qarm_sim.hil.twin_board import HIL, HILError, MAX_STRING_LENGTH, Clock, BufferOverflowMode`
(docs/real_arm.md). The calls and their argument order follow Quanser's QArm class (facts file):
open, is_valid, set_card_specific_options, set_double_property, read, write, the reader task
(task_create_reader, task_set_buffer_overflow_mode, task_start, task_read, task_stop,
task_delete) and close. The channel map is qarm_sim.hil.channels, the same the backend uses.

The board's clock is wall time since open (`clock`, injectable): every call first steps the twin
over the control periods that have passed (zero-order hold of the last writes, as the servo bus
holds them), so the arm moves on whether or not the program reads it. A duty written is the
motor's duty (the twin's xi is 1 and its disturbance off: the program adds its own). `log`
collects every read and write (card, channels, values) for tests; `read_error_at_s` makes the first
read at or after that board time fail, as an unplugged cable would. After `close`, the arm stays
powered with the board's last writes and modes (an assumption, docs/real_arm.md):
`motion_after_close` says how far it moves then.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from qarm_sim.disturbance import Disturbance
from qarm_sim.hil import channels as ch
from qarm_sim.sensors import dynamixel_velocity
from qarm_sim.specs import N_ARM
from qarm_sim.twin import QArmTwin, TwinConfig

MAX_STRING_LENGTH = 2048
MAX_CATCH_UP = 2500  # control periods stepped in one call at most (5 s): a longer stall loses board time
TEMPERATURE_C = 35.0  # what the twin's servos report


class HILError(Exception):
    """An error of the board, as Quanser's: `get_error_message()` says what."""

    def __init__(self, message: str, error_code: int = -1) -> None:
        super().__init__(message)
        self.error_code = error_code

    def get_error_message(self) -> str:
        return str(self)


class Clock(IntEnum):
    SYSTEM_CLOCK_1 = -1
    HARDWARE_CLOCK_0 = 0


class BufferOverflowMode(IntEnum):
    ERROR_ON_OVERFLOW = 0
    OVERWRITE_ON_OVERFLOW = 1
    DISCARD_ON_OVERFLOW = 2
    WAIT_ON_OVERFLOW = 3
    SYNCHRONIZED = 4


@dataclass
class _Task:
    analog: list[int]
    other: list[int]
    frequency: float = 0.0
    started_at: float = math.nan
    samples: int = 0
    overflow: int = int(BufferOverflowMode.ERROR_ON_OVERFLOW)


WRITABLE = {*ch.WRITE_POSITION, ch.WRITE_GRIPPER, *ch.WRITE_PWM, *ch.WRITE_LED}
READABLE_OTHER = set(ch.READ_OTHER)
READABLE_ANALOG = set(ch.READ_CURRENT)


def _channels(array: Any, n: int) -> list[int]:
    return [int(c) for c in np.asarray(array if array is not None else [], dtype=np.int64)[:n]]


class HIL:
    """The twin board. `config`: the twin (TwinConfig, or qarm_sim parameter names); `clock`: seconds."""

    def __init__(self, config: TwinConfig | dict[str, Any] | None = None,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 log: list[tuple[str, list[int], list[float]]] | None = None, read_error_at_s: float = 0.0) -> None:
        cfg = config if isinstance(config, TwinConfig) else TwinConfig.from_params(config or {})
        cfg.xi = [1.0] * N_ARM
        cfg.disturbance = Disturbance()
        cfg.modes = ["position"] * N_ARM  # a board that was just opened holds its joints
        self._config = cfg
        self.clock, self.sleep, self.log = clock, sleep, log
        self.twin: QArmTwin | None = None
        self.closed_twin: QArmTwin | None = None
        self.read_error_at_s = float(read_error_at_s)
        self._opened_at = 0.0
        self._tasks: dict[int, _Task] = {}
        self._pwm = np.zeros(N_ARM)
        self._goal = np.zeros(N_ARM)
        self.gripper = 0.0
        self.led = [0.0, 0.0, 0.0]
        self.options: dict[str, float] = {}
        self.properties: dict[int, float] = {}
        self._duty = np.zeros(N_ARM)

    # -- open and close --------------------------------------------------------------------
    def open(self, card_type: str, card_identifier: str) -> None:
        if card_type != ch.CARD:
            raise HILError(f"the twin board is a {ch.CARD}, not a {card_type!r}")
        self.identifier = str(card_identifier)
        self.twin = QArmTwin(self._config)
        self._goal = self.twin.q
        self.twin.servo.reset(self._goal)
        self._opened_at = self.clock()

    def is_valid(self) -> bool:
        return self.twin is not None

    def close(self) -> None:
        self._tasks.clear()
        self.closed_twin, self.twin = self.twin or self.closed_twin, None

    def last_writes(self, n: int) -> list[dict[str, list[Any]]]:
        """The last n writes in `log` (channels and values), oldest first."""
        writes = [(c, v) for kind, c, v in (self.log or []) if kind == "write"][-n:]
        return [{"channels": c, "values": v} for c, v in writes]

    def modes(self) -> list[str]:
        """Each joint's mode now (or at close)."""
        arm = self.twin or self.closed_twin
        return list(arm.config.modes) if arm is not None else []

    def motion_after_close(self, seconds: float) -> list[float]:
        """Per joint, how far the encoder angle moves in the `seconds` after close, the last writes held."""
        arm = self.closed_twin
        if arm is None:
            raise HILError("the board was not closed")
        self.twin, start, moved = arm, arm.read_encoders(arm.q), np.zeros(N_ARM)
        for _ in range(round(seconds / arm.period_s)):
            self._period(arm)
            moved = np.maximum(moved, np.abs(arm.read_encoders(arm.q) - start))
        self.twin = None
        return moved.tolist()

    def _arm(self) -> QArmTwin:
        if self.twin is None:
            raise HILError("the board is not open")
        return self.twin

    # -- configuration ---------------------------------------------------------------------
    def set_card_specific_options(self, options: str, max_length: int) -> None:
        arm = self._arm()
        if len(options) > max_length:
            raise HILError(f"card options longer than {max_length} characters")
        self._advance()
        self.options.update(ch.parse_options(options))
        modes = list(arm.config.modes)
        for k in range(N_ARM):
            value = self.options.get(f"j{k}_mode")
            if value is None:
                continue
            mode = "pwm" if int(value) == ch.MODE_PWM else "position"
            if mode == "position" and modes[k] != "position":  # torque on in position mode: hold here
                q = arm.q
                arm.servo.pos[k], arm.servo.vel[k], arm.servo.goal[k] = q[k], 0.0, q[k]
                self._goal[k] = q[k]
            modes[k] = mode
        arm.config.modes = modes
        arm.position_mask = np.array([m == "position" for m in modes])
        arm.any_position = bool(arm.position_mask.any())

    def set_double_property(self, properties: Sequence[int], num_properties: int, buffer: Sequence[float]) -> None:
        self._arm()
        for p, v in zip(list(properties)[:num_properties], list(buffer)[:num_properties], strict=True):
            self.properties[int(p)] = float(v)

    # -- the arm's physical state, for the supervisor that takes over a dead node's board ----
    def state(self) -> np.ndarray:
        """The time, MuJoCo's qpos and qvel, the position servos' profile (pos, vel, goal)."""
        arm = self._arm()
        return np.concatenate([[arm.time_ns * 1e-9], arm.data.qpos, arm.data.qvel, arm.servo.pos, arm.servo.vel,
                               arm.servo.goal])

    def restore(self, state: np.ndarray) -> None:
        """Put the arm in a `state()` of another twin board of the same make-up; the clock runs on from there."""
        arm = self._arm()
        nq, nv = arm.model.nq, arm.model.nv
        arm.data.qpos[:], arm.data.qvel[:] = state[1:1 + nq], state[1 + nq:1 + nq + nv]
        arm.set_state(arm.q, arm.qd)  # and MuJoCo's forward pass over the whole state
        arm.servo.pos, arm.servo.vel, arm.servo.goal = (v.copy() for v in state[1 + nq + nv:].reshape(3, N_ARM))
        arm.time_ns = round(state[0] * 1e9 / arm.config.period_ns) * arm.config.period_ns
        self._opened_at = self.clock() - arm.time_ns * 1e-9

    # -- the board's clock -----------------------------------------------------------------

    def board_time(self) -> float:
        """Seconds of board time the twin has stepped."""
        return self._arm().time_ns * 1e-9

    def _advance(self) -> None:
        arm = self._arm()
        due = math.floor((self.clock() - self._opened_at) / arm.period_s + 1e-9)
        behind = due - round(arm.time_ns / arm.config.period_ns)
        if behind > MAX_CATCH_UP:
            self._opened_at += (behind - MAX_CATCH_UP) * arm.period_s
            behind = MAX_CATCH_UP
        for _ in range(max(0, behind)):
            self._period(arm)

    def _period(self, arm: QArmTwin) -> None:
        """One control period of the arm with the board's last writes held."""
        arm.set_u(self._pwm)
        arm.set_position_goal(self._goal)
        self._duty = arm.step().duty

    # -- immediate I/O ---------------------------------------------------------------------
    def read(self, analog_channels: Any, num_analog_channels: int, encoder_channels: Any,
             num_encoder_channels: int, digital_channels: Any, num_digital_channels: int, other_channels: Any,
             num_other_channels: int, analog_buffer: Any, encoder_buffer: Any, digital_buffer: Any,
             other_buffer: Any) -> None:
        self._arm()
        if num_encoder_channels or num_digital_channels:
            raise HILError("the qarm_usb has no encoder or digital inputs; its angles are other channels 1000-1004")
        self._advance()
        if 0.0 < self.read_error_at_s <= self.board_time():
            self.read_error_at_s = 0.0
            raise HILError("read failed (the twin board's injected read error)")
        self._fill(_channels(analog_channels, num_analog_channels), analog_buffer,
                   _channels(other_channels, num_other_channels), other_buffer)

    def _fill(self, analog: list[int], analog_buffer: Any, other: list[int], other_buffer: Any) -> None:
        values = self._values()
        for buf, chans, known in ((analog_buffer, analog, READABLE_ANALOG), (other_buffer, other, READABLE_OTHER)):
            bad = [c for c in chans if c not in known]
            if bad:
                raise HILError(f"channel(s) {bad} cannot be read on a {ch.CARD}")
            for i, c in enumerate(chans):
                buf[i] = values[("a", c) if buf is analog_buffer else ("o", c)]
        if self.log is not None:
            self.log.append(("read", [*analog, *other], [values[("a", c)] for c in analog]
                             + [values[("o", c)] for c in other]))

    def _values(self) -> dict[tuple[str, int], float]:
        arm = self._arm()
        q, qd = arm.read_encoders(arm.q), arm.qd
        current = arm.motors.current(self._duty, qd)
        speed = dynamixel_velocity(qd)
        out: dict[tuple[str, int], float] = {}
        for k in range(N_ARM + 1):
            joint = k < N_ARM
            out["o", ch.READ_POSITION[k]] = float(q[k]) if joint else self.gripper
            out["o", ch.READ_SPEED[k]] = float(speed[k]) if joint else 0.0
            out["o", ch.READ_TEMPERATURE[k]] = TEMPERATURE_C
            out["o", ch.READ_PWM[k]] = float(self._duty[k]) if joint else 0.0
            out["a", ch.READ_CURRENT[k]] = float(current[k]) if joint else 0.0
        return out

    def write(self, analog_channels: Any, num_analog_channels: int, pwm_channels: Any, num_pwm_channels: int,
              digital_channels: Any, num_digital_channels: int, other_channels: Any, num_other_channels: int,
              analog_buffer: Any, pwm_buffer: Any, digital_buffer: Any, other_buffer: Any) -> None:
        self._arm()
        if num_analog_channels or num_pwm_channels or num_digital_channels:
            raise HILError("the qarm_usb takes its commands on other channels (1000-1004, 11000-11007)")
        chans = _channels(other_channels, num_other_channels)
        values = [float(v) for v in np.asarray(other_buffer, dtype=float)[:num_other_channels]]
        bad = [c for c in chans if c not in WRITABLE]
        if bad:
            raise HILError(f"channel(s) {bad} cannot be written on a {ch.CARD}")
        if not all(math.isfinite(v) for v in values):
            raise HILError(f"non-finite value written: {values}")
        self._advance()
        for c, v in zip(chans, values, strict=True):
            if c in ch.WRITE_PWM:
                self._pwm[ch.WRITE_PWM.index(c)] = min(max(v, -1.0), 1.0)
            elif c in ch.WRITE_POSITION:
                self._goal[ch.WRITE_POSITION.index(c)] = v
            elif c == ch.WRITE_GRIPPER:
                self.gripper = min(max(v, 0.0), 1.0)
            else:
                self.led[ch.WRITE_LED.index(c)] = v
        if self.log is not None:
            self.log.append(("write", chans, values))

    # -- the reader task (paced by the board's clock) --------------------------------------
    def task_create_reader(self, samples_in_buffer: int, analog_channels: Any, num_analog_channels: int,
                           encoder_channels: Any, num_encoder_channels: int, digital_channels: Any,
                           num_digital_channels: int, other_channels: Any, num_other_channels: int) -> int:
        self._arm()
        if num_encoder_channels or num_digital_channels:
            raise HILError("the qarm_usb has no encoder or digital inputs")
        handle = len(self._tasks) + 1
        self._tasks[handle] = _Task(_channels(analog_channels, num_analog_channels),
                                    _channels(other_channels, num_other_channels))
        return handle

    def _task(self, task: int) -> _Task:
        if task not in self._tasks:
            raise HILError(f"no task {task!r} on this board")
        return self._tasks[task]

    def task_set_buffer_overflow_mode(self, task: int, mode: int) -> None:
        self._task(task).overflow = int(mode)

    def task_start(self, task: int, clock: int, frequency: float, num_samples: int) -> None:
        t = self._task(task)
        if not frequency > 0.0:
            raise HILError(f"task frequency must be > 0, got {frequency}")
        t.frequency, t.started_at, t.samples = float(frequency), self.clock(), 0

    def task_read(self, task: int, num_samples: int, analog_buffer: Any, encoder_buffer: Any, digital_buffer: Any,
                  other_buffer: Any) -> int:
        """Wait for the task's next sample (OVERWRITE_ON_OVERFLOW: the newest, skipping those missed)."""
        t = self._task(task)
        if math.isnan(t.started_at):
            raise HILError("task_read before task_start")
        due = t.started_at + (t.samples + 1) / t.frequency
        wait = due - self.clock()
        if wait > 0:
            self.sleep(wait)
        elif t.overflow == BufferOverflowMode.OVERWRITE_ON_OVERFLOW:
            t.samples = max(t.samples, math.floor((self.clock() - t.started_at) * t.frequency) - 1)
        t.samples += 1
        self._advance()
        self._fill(t.analog, analog_buffer, t.other, other_buffer)
        return int(num_samples)

    def task_stop(self, task: int) -> None:
        self._task(task).started_at = math.nan

    def task_delete(self, task: int) -> None:
        self._tasks.pop(task, None)
