"""The arm's clock: when a control period is stepped (no rclpy; the node hands in its timers).

- wall: a steady timer at control_rate_hz x real_time_factor, like the hardware. A command
  that has not arrived by the next tick is late (counted); ticks before the first command are
  counted apart. A tick that is itself late by over 1.5 periods restarts the period
  (`overrun_ticks`) instead of catching up, so the controller always gets a whole period.
- lockstep: one period per command answering the latest state (deterministic, as fast as the
  loop goes). A state nobody answered is republished; after `lockstep_timeout_s` of wall time
  the sim steps torque-off (`missed_commands`). A slow recorder slows the loop and loses
  nothing (`record_backpressure`, see recorder_supervisor).
Either way time stops at `max_sim_time` (final diagnostics published once) and while paused.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from qarm_ros.interface import BACKLOG
from qarm_sim.loop import ArmLoop

REPUBLISH_AFTER_S = 0.2  # lockstep: a state nobody answered goes out again after this much wall time
HELD_SAY_EVERY_S = 2.0


class Timer(Protocol):
    def reset(self) -> None: ...
    def cancel(self) -> None: ...


@dataclass
class ClockCounters:
    late_commands: int = 0
    ticks_before_first_command: int = 0
    missed_commands: int = 0
    overrun_ticks: int = 0
    recorder_holds: int = 0


class SimClock:
    """Paces `loop`: steps it and has the state published (`publish(republish)`), in lockstep or on the wall.

    take_waiting: handle commands already received but not yet dispatched (rclpy runs a ready
    timer before a ready subscription, so a command in time would be applied a period late).
    backlog, recorder_alive: the recorder's messages not yet taken, and whether it runs.
    final: publish the counts a recorder must match, once, at max_sim_time.
    timer(period_s, callback): a steady wall-clock timer.
    """

    def __init__(self, loop: ArmLoop, publish: Callable[[bool], None], final: Callable[[], None],
                 take_waiting: Callable[[], None], backlog: Callable[[], int], recorder_alive: Callable[[], bool],
                 timer: Callable[[float, Callable[[], None]], Timer], log: Callable[[str, str], None],
                 now: Callable[[], float] = time.monotonic) -> None:
        self.loop = loop
        self.settings = loop.settings
        self.publish = publish
        self.final = final
        self.take_waiting = take_waiting
        self.backlog = backlog
        self.recorder_alive = recorder_alive
        self.log = log
        self.now = now
        self.counters = ClockCounters()
        self.lockstep = self.settings.lockstep
        self.waiting_since = now()
        self.held_since: float | None = None  # lockstep held for the recorder since (backpressure)
        self._held_said = 0.0
        self._end_reported = False
        self.wall_timer: Timer | None = None
        if self.lockstep:
            timer(0.1, self.lockstep_watch)
        else:
            self.tick_period = 1.0 / (self.settings.control_rate_hz * self.settings.real_time_factor)
            self.last_tick = math.nan
            self.wall_timer = timer(self.tick_period, self.wall_tick)

    def _step(self) -> None:
        self.loop.step()
        self.publish(False)

    def _stopped(self) -> bool:
        return self.report_end() or not self.loop.ready or self.loop.paused

    def started(self) -> None:
        """The first state is out: the wait for its command starts now."""
        self.waiting_since = self.now()

    def resumed(self) -> None:
        """Un-paused. Lockstep: the latest state's answer, if it came while paused, steps now (the state is
        not sent twice); else the state goes out again, and the wait for its command starts now."""
        if not self.lockstep:
            return
        self.waiting_since = self.now()
        if self.loop.answered:
            self.advance()
        else:
            self.publish(True)

    def advance(self) -> None:
        """Lockstep: the latest state was answered; step one period."""
        loop = self.loop
        if loop.paused or loop.at_end() or not loop.ready or self.held():
            return
        self._step()
        self.waiting_since = self.now()

    def held(self) -> bool:
        """Lockstep backpressure: the recorder is over BACKLOG messages behind; step when it catches up."""
        if not self.settings.record_backpressure or self.backlog() <= BACKLOG:
            if self.held_since is not None:
                self.held_since = None
                self.waiting_since = self.now()
            return False
        if self.held_since is None:
            self.held_since = self.now()
            self.counters.recorder_holds += 1
        return True

    def on_recorder_progress(self) -> None:
        if self.lockstep and self.held_since is not None and not self.held():
            self.advance()

    def report_end(self) -> bool:
        """At max_sim_time: publish final diagnostics once (the counts a recorder must match)."""
        if not self.loop.at_end():
            return False
        if not self._end_reported:
            self._end_reported = True
            self.final()
            self.log("info", f"reached max_sim_time = {self.settings.max_sim_time} s: paused")
        return True

    def lockstep_watch(self) -> None:
        """Republish a state nobody answered (paused too: the loop may have matched after it went out);
        running, after the timeout, step torque-off."""
        loop = self.loop
        if loop.paused and loop.ready and not loop.answered and self.now() - self.waiting_since > REPUBLISH_AFTER_S:
            self.publish(True)
            self.waiting_since = self.now()
        if self._stopped():
            return
        if self.held_since is not None:  # waiting for the recorder, not for a command
            waited = self.now() - self.held_since
            if not self.recorder_alive():
                self.on_recorder_progress()
            elif waited > HELD_SAY_EVERY_S and waited - self._held_said > HELD_SAY_EVERY_S:
                self._held_said = waited
                self.log("warning", f"lockstep waits {waited:.0f} s for the recorder to take its messages: "
                                    "nothing is lost, the loop is slower")
            return
        self._held_said = 0.0
        waited = self.now() - self.waiting_since
        if self.loop.got_first_command and waited > float(self.settings.lockstep_timeout_s):
            self.counters.missed_commands += 1
            self.loop.lockstep_timeout()
            self._step()
            self.waiting_since = self.now()
        elif waited > REPUBLISH_AFTER_S:
            self.publish(True)

    def wall_tick(self) -> None:
        if not self.loop.ready and not self.loop.paused:
            self.loop.backend.idle()  # before the first state: a real arm's board is kept current
        if self._stopped():
            return
        now = self.now()
        if now - self.last_tick > 1.5 * self.tick_period:
            # This tick is late (the sim itself was not scheduled): restart the period from now
            # rather than catch up, so the controller still gets a whole period to answer, as
            # on the hardware's clocked loop. Sim time stays exact; wall time slips.
            self.counters.overrun_ticks += 1
            assert self.wall_timer is not None
            self.wall_timer.reset()
        self.last_tick = now
        if not self.loop.answered:
            self.take_waiting()
        if not self.loop.answered:
            # Before the first command the controller is not running yet: counted apart.
            if self.loop.got_first_command:
                self.counters.late_commands += 1
            else:
                self.counters.ticks_before_first_command += 1
        self._step()
