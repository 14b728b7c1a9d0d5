"""The arm's control loop without ROS: a backend, the commands it takes, its watchdog and counters.

The arm's node (qarm_sim.node) wires this to topics, a clock and services; everything that
decides what the arm does is here, unit-tested without DDS. The backend is the seam between
the loop and an arm: the twin (qarm_sim.twin.QArmTwin) is one; a real arm is another.

A command answers a state: a PWM command carries the stamp of the state it answers. In
lockstep only an answer to the latest state counts (the clock steps on it); on the wall
clock a late answer is applied, as the hardware would, unless it is older than the watchdog.
The watchdog (`command_timeout_s` of the backend's time without a valid command) guards the
PWM joints, said once. Its answer, and that of the estop and of the backend's own faults, is the
settings' `fault_action`: hold (every joint in position mode at its present angle) or limp (zero
duty on the PWM joints; joints in position mode hold their goal).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from qarm_sim.readings import NS_PER_S, Reading, StepTruth
from qarm_sim.settings import SimSettings
from qarm_sim.validation import (
    GRIPPER_CLOSED_RAD,
    CommandRejected,
    Watchdog,
    effort_command,
    gripper_goal,
    led_rgb,
    position_command,
)

Vec = NDArray[np.float64]


class ArmBackend(Protocol):
    """An arm with the QArm's hardware interface, stepped one control period at a time."""

    kind: str  # "twin", or the real arm's board
    has_ground_truth: bool  # the true state is known (a twin)
    pausable: bool  # time can stop (a twin); a real arm's cannot
    time_ns: int  # the backend's clock: sim time, or the board's since start
    torque_enabled: bool
    position_mask: NDArray[np.bool_]  # joints in position mode
    any_position: bool

    @property
    def modes(self) -> list[str]: ...
    @property
    def control_rate_hz(self) -> float: ...
    @property
    def q(self) -> Vec: ...
    @property
    def qd(self) -> Vec: ...
    def measure(self) -> Reading: ...
    def step(self) -> StepTruth: ...
    def set_u(self, u: Vec) -> None: ...
    def set_position_goal(self, goal: Vec) -> None: ...
    def torque_off(self) -> None: ...
    def pwm_off(self) -> None: ...
    def reset(self, pose: Vec | None = None) -> None: ...
    def set_gripper(self, closed: float) -> None: ...
    def set_led(self, rgb: list[float]) -> None: ...
    def take_fault(self) -> str | None: ...
    def idle(self) -> None: ...  # a wall-clock period before the first state (a real arm's board is read)
    def close(self) -> None: ...


class ProblemLog(Protocol):
    """Rejected inputs, counted by kind (qarm_ros.logs.ThrottledLog)."""

    def __call__(self, kind: str, message: str) -> None: ...


@dataclass
class LoopCounters:
    commands: int = 0  # valid commands taken
    estops: int = 0  # the arm stopped (estop service, a speed trip, a board error) until re-armed
    watchdog_trips: int = 0
    duty_clipped_steps: int = 0
    torque_off_steps: int = 0
    steps: int = 0


class ArmLoop:
    """One arm: its backend, the command state, and one step() per control period."""

    def __init__(self, backend: ArmBackend, settings: SimSettings, problems: ProblemLog,
                 log: Callable[[str, str], None]) -> None:
        self.backend = backend
        self.settings = settings
        self.problems = problems
        self.log = log  # (level, text)
        self.counters = LoopCounters()
        self.paused = bool(settings.start_paused)
        self.ready = False  # the first state is out (after the recorder matched)
        self.clip_steps = np.zeros(len(backend.modes), dtype=int)
        self.last_truth: StepTruth | None = None
        self.last_cmd_stamp: int | None = None
        self.got_first_command = False
        self.watchdog = Watchdog()
        self.torque_off_reported = False
        self.stopped: str | None = None  # why the arm is stopped until re-armed (estop), or None
        self.gripper = 0.0
        self.gripper_goal = 0.0
        self.led = [0.0, 0.0, 0.0]

    @property
    def time_ns(self) -> int:
        return self.backend.time_ns

    @property
    def time(self) -> float:
        """The backend's time in seconds."""
        return self.backend.time_ns / NS_PER_S

    @property
    def answered(self) -> bool:
        """The latest state has its command."""
        return self.last_cmd_stamp == self.backend.time_ns

    def at_end(self) -> bool:
        end = float(self.settings.max_sim_time)
        return end > 0.0 and self.time >= end - 1e-12

    # -- commands --------------------------------------------------------------------------
    def _reject(self, exc: CommandRejected) -> None:
        self.problems(exc.kind, str(exc))

    def effort(self, stamp: int, names: Sequence[str], efforts: Sequence[float]) -> bool:
        """A joint_effort_cmd (u_k by joint name); True when it answers the latest state in lockstep."""
        try:
            u = effort_command(names, efforts, ~self.backend.position_mask)
            self._check_running("joint_effort_cmd")
        except CommandRejected as exc:
            self._reject(exc)
            return False
        now = self.backend.time_ns
        lockstep = self.settings.lockstep
        if stamp > now:
            self.problems("future_command", f"joint_effort_cmd stamped {stamp * 1e-9:.3f} s, after the latest "
                                            f"state ({now * 1e-9:.3f} s); ignored")
            return False
        too_old = stamp != now if lockstep else now - stamp > self.settings.command_timeout_ns
        if too_old:
            self.problems("stale_command", f"joint_effort_cmd answers the state of {stamp * 1e-9:.3f} s, "
                                           f"not the latest ({now * 1e-9:.3f} s); ignored")
            return False
        self._accept(stamp)
        self.backend.set_u(u)
        return lockstep and stamp == self.backend.time_ns

    def position(self, data: Sequence[float]) -> bool:
        """A joint_position_cmd (4 angles); True when, in lockstep with every joint in position mode, it steps."""
        try:
            goal, clipped = position_command(data)
            self._check_running("joint_position_cmd")
        except CommandRejected as exc:
            self._reject(exc)
            return False
        if clipped:
            self.problems("position_clipped", "joint_position_cmd: goal clipped to the joint limits")
        self._accept(self.backend.time_ns)
        self.backend.set_position_goal(goal)
        return self.settings.lockstep and all(m == "position" for m in self.backend.modes)

    def _check_running(self, topic: str) -> None:
        if self.stopped is not None:
            raise CommandRejected("while_stopped", f"{topic} ignored: the arm is stopped ({self.stopped}); "
                                                   "call the rearm service")

    def _accept(self, stamp: int) -> None:
        self.counters.commands += 1
        self.last_cmd_stamp = stamp
        self.watchdog.fed(self.backend.time_ns)
        self.got_first_command = True
        if self.torque_off_reported:
            self.log("info", "valid commands again: torque on")
            self.torque_off_reported = False

    def set_gripper(self, value: float) -> None:
        try:
            self.gripper_goal = gripper_goal(value)
        except CommandRejected as exc:
            self._reject(exc)
            return
        self.backend.set_gripper(float(value))

    def set_led(self, data: Sequence[float]) -> None:
        try:
            self.led = led_rgb(data)
        except CommandRejected as exc:
            self._reject(exc)
            return
        self.backend.set_led(list(self.led))

    # -- one control period ----------------------------------------------------------------
    def _watch(self) -> None:
        """The watchdog, checked before every step: it guards the PWM joints only.

        A joint in position mode holds its latest goal (from the start: the pose at start-up or
        reset) until the next one, as Quanser's driver rewrites its latest command every tick
        and a Dynamixel in position mode holds its goal. With PWM joints beside them, the
        watchdog zeroes only the PWM joints' u.
        """
        arm = self.backend
        if arm.position_mask.all() or not arm.torque_enabled or self.watchdog.tripped or self.stopped:
            return
        if not arm.pausable and not self.got_first_command:  # a real arm's start-up hold: position mode
            return
        if not self.watchdog.expired(arm.time_ns, self.settings.command_timeout_ns):
            return
        self.watchdog.tripped = True
        if arm.any_position:
            arm.pwm_off()
            what = (self.safe_state if self.settings.fault_action == "hold" else
                    "PWM joints at zero duty; position-mode joints hold their goal")
        else:
            arm.torque_off()
            what = self.safe_state
        self.counters.watchdog_trips += 1
        if not self.torque_off_reported:
            self.log("warning", f"no valid command for {self.settings.command_timeout_s} s of sim time: {what}")
            self.torque_off_reported = True

    def step(self) -> None:
        """One control period: the watchdog, the backend's step, the counters, the gripper's motion."""
        self._watch()
        self.last_truth = truth = self.backend.step()
        fault = self.backend.take_fault()
        if fault is not None and self.stopped is None:
            self.estop(fault)
        c = self.counters
        c.steps += 1
        c.torque_off_steps += int(not self.backend.torque_enabled)
        self.clip_steps += truth.duty_clipped
        c.duty_clipped_steps += int(truth.duty_clipped.any())
        rate = GRIPPER_CLOSED_RAD * 2.0 / self.backend.control_rate_hz  # the gripper at its rated speed
        self.gripper += max(-rate, min(rate, self.gripper_goal - self.gripper))

    def lockstep_timeout(self) -> None:
        """No command for the latest state within lockstep_timeout_s: the next period steps torque-off."""
        self.problems("lockstep_timeout", "no command for the last state within lockstep_timeout_s")
        self.backend.torque_off()

    @property
    def safe_state(self) -> str:
        """What the arm does on a fault (`fault_action`), in words."""
        if self.settings.fault_action == "hold":
            return "torque off: holding every joint in position mode at its present angle"
        return "torque off (zero duty)"

    def estop(self, reason: str) -> None:
        """The safe state now (`fault_action`: hold or limp); commands are refused until `rearm` (libfranka's
        reflex, latched)."""
        self.backend.torque_off()
        if self.stopped is None:
            self.counters.estops += 1
            self.log("error", f"arm stopped: {reason}; {self.safe_state} until the rearm service is called")
        self.stopped = reason

    def rearm(self) -> str:
        """Take commands again; the torque comes on with the next valid one. Returns what was cleared."""
        was, self.stopped = self.stopped, None
        self.watchdog.fed(self.backend.time_ns)
        self.watchdog.tripped = False
        if was is not None:
            self.log("info", f"re-armed after: {was}; the torque comes on with the next valid command")
        return was or "nothing (the arm was running)"

    def finish(self) -> None:
        """At the end of a run (max_sim_time): a real arm, whose time does not stop, takes its safe state."""
        if not self.backend.pausable:
            self.backend.torque_off()

    def reset(self, pose: Vec) -> None:
        """Back to `pose` at rest, time 0 (the twin only)."""
        self.backend.reset(pose)
        self.watchdog.fed(0)

    # -- what the state messages carry -----------------------------------------------------
    def signals(self) -> dict[str, list[float]]:
        """The latest state by the wire interface's meanings, arm joints only (the gripper apart)."""
        arm, now = self.backend, self.backend.time_ns
        reading = arm.measure()
        out = {"y": reading.position.tolist(), "speed": reading.velocity.tolist(),
               "current": reading.current.tolist()}
        if arm.has_ground_truth:
            tr = self.last_truth
            n = len(arm.modes)
            if tr is None or tr.stamp_ns != now:  # no period ends here (start, reset): the state, at rest
                out.update(q=arm.q.tolist(), qd=arm.qd.tolist(), qdd_mean=[0.0] * n, torque=[0.0] * n)
            else:
                out.update(q=tr.position.tolist(), qd=tr.velocity.tolist(), qdd_mean=tr.acceleration.tolist(),
                           torque=tr.torque.tolist())
        tr = self.last_truth
        out["duty"] = tr.duty.tolist() if tr is not None and tr.stamp_ns == now else [0.0] * len(arm.modes)
        return out

    def gripper_signals(self) -> dict[str, float]:
        """The gripper's values where a message names it (joint_states): its angle, at rest, no current."""
        return {"y": self.gripper}
