"""The real arm as the arm loop's backend (qarm_sim.loop.ArmBackend), over a HIL card: Quanser's
`qarm_usb` or the twin board, both with the channel map of qarm_sim.hil.channels.

Pacing is the node's (its 500 Hz wall-clock timer): each `step()` reads the board once (the state
at the end of the period). Its stamp is the real time since the first period, in whole periods: a
real arm moves on while the host is late, so a late tick is stamped later, and the periods it
skipped are counted (`skipped_periods`); the controller's observers propagate over the gap.
A command is written as soon as it arrives (`set_u`), so it acts over the rest of the period, as
the sim applies it: duty v_k = xi_k (u_k + delta_k) on the PWM joints, bounded and zoned by the
safety rules (qarm_sim.hil.safety) on the latest reading. Every write is the same 12 "other"
channels Quanser's QArm class writes: the joint angle goals, the gripper, the joint PWM, the LED.

Start-up holds: the card opens with every joint in position mode at its present angle, and
switches the PWM joints to PWM with the first effort command (no jump). A fault (the watchdog,
estop, a speed trip, a board error) and every way out (the end of the run, close) answer by
`fault_action`: hold (the default: every joint back in position mode at its present measured
angle, the servos holding it, as at start-up, so that the next effort command after a re-arm takes
over as the first one did) or limp (zero PWM; joints in position mode hold their goal). A board
error latches a fault, said in one line.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qarm_sim.disturbance import Disturbance
from qarm_sim.hil import channels as ch
from qarm_sim.hil.safety import Guarded, SafetyCounters, SafetyLimits, guard
from qarm_sim.readings import NS_PER_S, Reading, StepTruth
from qarm_sim.specs import N_ARM

Vec = NDArray[np.float64]
WRITE_OTHER = np.array([*ch.WRITE_POSITION, ch.WRITE_GRIPPER, *ch.WRITE_PWM, *ch.WRITE_LED], dtype=np.int32)
READ_OTHER = np.array(ch.READ_OTHER, dtype=np.int32)
READ_ANALOG = np.array(ch.READ_CURRENT, dtype=np.int32)
N5 = N_ARM + 1  # the joints and the gripper


class HILArm:
    """A QArm on an opened HIL card (`card`, raising `error`), as the loop's backend."""

    has_ground_truth = False
    pausable = False

    def __init__(self, card: Any, error: type[Exception], options_length: int, board: str, modes: list[str],
                 xi: list[float], disturbance: Disturbance, limits: SafetyLimits, control_rate_hz: float,
                 log: Callable[[str, str], None], now: Callable[[], float] = time.monotonic,
                 fault_action: str = "hold") -> None:
        self.card, self.error, self.options_length = card, error, options_length
        self.fault_action = fault_action  # qarm_sim.settings.FAULT_ACTIONS
        self.heartbeat: Callable[[], None] | None = None  # after every good read (the node's dead man)
        self.kind = f"hil_{board}"
        self._modes = list(modes)
        self.xi = np.asarray(xi, dtype=float)
        self.disturbance = disturbance
        self.limits = limits
        self.rate = float(control_rate_hz)
        self.period_ns = round(NS_PER_S / self.rate)
        self.log = log
        self.now = now
        self.safety = SafetyCounters()
        self.time_ns = 0
        self.periods = 0  # whole periods since the first step's start (its `now` less one period)
        self.skipped_periods = 0
        self._t0 = math.nan
        self.position_mask = np.array([m == "position" for m in modes])
        self.any_position = bool(self.position_mask.any())
        self.torque_enabled = True
        self.u = np.zeros(N_ARM)
        self.goal = np.zeros(N_ARM)
        self.gripper = 0.0
        self.led = [0.0, 0.0, 0.0]
        self.board_errors = 0
        self._fault: str | None = None
        self._said_zone = [False] * N_ARM
        self._pwm_on = False  # the PWM joints are in PWM mode (after the first effort command)
        self._guarded = Guarded.off()
        self._written: Vec | None = None
        self._other = np.zeros(len(READ_OTHER))
        self._analog = np.zeros(len(READ_ANALOG))
        self._call(self.card.set_card_specific_options, ch.card_options(["position"] * N_ARM), options_length)
        self._call(self.card.set_double_property, np.array(ch.GAIN_PROPERTIES, dtype=np.int32),
                   len(ch.GAIN_PROPERTIES), np.array(ch.GAIN_VALUES, dtype=float))
        self._read()
        self.goal = self.reading.position.copy()  # the start-up hold: here, in position mode
        self._write(np.zeros(N_ARM))

    # -- the board ---------------------------------------------------------------------------
    def _call(self, fn: Callable[..., Any], *args: Any) -> bool:
        try:
            fn(*args)
            return True
        except self.error as exc:
            self.board_errors += 1
            get = getattr(exc, "get_error_message", None)
            text = str(get() if callable(get) else exc).splitlines()[0]
            if self._fault is None:
                self._fault = f"board error: {text}"
            return False

    def _read(self) -> None:
        if self._call(self.card.read, READ_ANALOG, len(READ_ANALOG), None, 0, None, 0, READ_OTHER, len(READ_OTHER),
                      self._analog, None, None, self._other):
            o = self._other
            self.reading = Reading(o[0:N_ARM].copy(), o[N5:N5 + N_ARM].copy(), self._analog[:N_ARM].copy())
            self.temperature = o[2 * N5:2 * N5 + N_ARM].copy()
            self.pwm_read = o[3 * N5:3 * N5 + N_ARM].copy()
            if self.heartbeat is not None:
                self.heartbeat()
        elif not hasattr(self, "reading"):
            raise RuntimeError(f"cannot read the {ch.CARD}: {self._fault}")

    def _write(self, duty: Vec) -> None:
        values = np.array([*self.goal, ch.gripper_write(self.gripper), *duty, *self.led], dtype=float)
        if self._call(self.card.write, None, 0, None, 0, None, 0, WRITE_OTHER, len(WRITE_OTHER), None, None, None,
                      values):
            self._written = duty.copy()

    def _switch_to_pwm(self) -> None:
        if not self._pwm_on:
            self._pwm_on = True
            self._call(self.card.set_card_specific_options, ch.card_options(self._modes), self.options_length)

    def _hold(self) -> None:
        """Every joint to position mode at its present measured angle: the goals first, then the mode, so that a
        servo switched to position mode is already told to stay where it is."""
        self.goal = self.reading.position.copy()
        self._write(np.zeros(N_ARM))
        if self._pwm_on:
            self._pwm_on = False
            self._call(self.card.set_card_specific_options, ch.card_options(["position"] * N_ARM),
                       self.options_length)

    # -- what the loop asks of a backend ------------------------------------------------------------
    @property
    def modes(self) -> list[str]:
        return self._modes

    @property
    def control_rate_hz(self) -> float:
        return self.rate

    @property
    def q(self) -> Vec:
        return self.reading.position.copy()

    @property
    def qd(self) -> Vec:
        return self.reading.velocity.copy()

    def measure(self) -> Reading:
        return self.reading

    def _duty(self) -> Vec:
        """v = xi (u + delta) on the PWM joints, through the safety rules; 0 with the torque off."""
        if not self.torque_enabled or not self._pwm_on:
            self._guarded = Guarded.off()
            return self._guarded.duty
        wanted = np.where(self.position_mask, 0.0, self.xi * (self.u + self.disturbance(self.time_ns / NS_PER_S)))
        g = self._guarded = guard(self.limits, wanted, self.reading.position, self.reading.velocity)
        for k in np.flatnonzero(g.zoned & ~self.position_mask):
            self.safety.limit_zone_steps[k] += 1
            if not self._said_zone[k]:
                self._said_zone[k] = True
                self.log("warning", f"joint {k} in its limit zone: duty towards the limit zeroed (said once)")
        for k in np.flatnonzero(g.cut):
            self.safety.max_duty_steps[k] += 1
        return g.duty

    def _apply(self) -> None:
        duty = self._duty()
        if self._written is None or not np.array_equal(duty, self._written):
            self._write(duty)

    def set_u(self, u: Vec) -> None:
        self.u = np.asarray(u, dtype=float).copy()
        self.torque_enabled = True
        self._switch_to_pwm()
        self._apply()

    def set_position_goal(self, goal: Vec) -> None:
        """Goals of the joints in position mode; the PWM joints held after a fault keep their held angles."""
        self.goal = np.where(self.position_mask, np.asarray(goal, dtype=float), self.goal)
        self.torque_enabled = self.torque_enabled or self._pwm_on or bool(self.position_mask.all())
        self._write(self._duty())

    def torque_off(self) -> None:
        """The safe state, now, by `fault_action`: hold every joint in position mode at its present angle, or
        limp (zero PWM on every joint; joints in position mode hold where they are)."""
        self.u = np.zeros(N_ARM)
        self.torque_enabled = False
        if self.fault_action == "hold":
            self._hold()
            return
        self.goal = np.where(self.position_mask, self.reading.position, self.goal)
        self._write(np.zeros(N_ARM))

    def pwm_off(self) -> None:
        """The watchdog's answer beside position-mode joints: hold as torque_off, or limp (zero u on the PWM
        joints)."""
        if self.fault_action == "hold":
            self.torque_off()
            return
        self.u = np.zeros(N_ARM)
        self._apply()

    def set_gripper(self, closed: float) -> None:
        self.gripper = float(closed)
        self._write(self._written if self._written is not None else np.zeros(N_ARM))

    def set_led(self, rgb: list[float]) -> None:
        self.led = list(rgb)
        self._write(self._written if self._written is not None else np.zeros(N_ARM))

    def reset(self, pose: Vec | None = None) -> None:
        raise ValueError("a real arm cannot be reset to a pose")

    def take_fault(self) -> str | None:
        """A new fault (a speed trip, a board error) once; the loop then stops the arm until re-armed."""
        fault, self._fault = self._fault, None
        return fault

    def idle(self) -> None:
        """Read the board while nothing steps yet (before the first state): its reading stays the present one,
        and a board that steps its arm when called (the twin board) does not fall behind."""
        self._read()

    def step(self) -> StepTruth:
        """One control period has passed: read the state at its end, then hold the command for the next."""
        applied = self._written if self._written is not None else np.zeros(N_ARM)
        self._read()
        now = self.now()
        if math.isnan(self._t0):
            self._t0 = now - 1.0 / self.rate
        due = round((now - self._t0) * self.rate)
        self.skipped_periods += max(0, due - self.periods - 1)
        self.periods = max(self.periods + 1, due)
        self.time_ns = self.periods * self.period_ns
        r = self.reading
        fast = np.abs(r.velocity) > self.limits.speed_limit
        if fast.any() and self.torque_enabled and self._fault is None:
            self.safety.speed_trips += 1
            joints = ", ".join(f"{k}: {r.velocity[k]:.2f} rad/s" for k in np.flatnonzero(fast))
            self._fault = f"speed limit {self.limits.speed_limit} rad/s exceeded ({joints})"
        self._apply()
        nan = np.full(N_ARM, math.nan)
        delta = self.disturbance(self.time_ns / NS_PER_S - 1.0 / self.rate)
        return StepTruth(stamp_ns=self.time_ns, position=r.position, velocity=r.velocity, acceleration=nan,
                         torque=nan, duty=self.pwm_read if np.isfinite(self.pwm_read).all() else applied,
                         duty_clipped=self._guarded.cut | self._guarded.zoned, disturbance=delta, current=r.current)

    def close(self) -> None:
        """The safe state of `fault_action` (hold: every joint in position mode at its present angle), then close
        the card (every way out of the node comes here)."""
        self.torque_off()
        self._call(self.card.close)
