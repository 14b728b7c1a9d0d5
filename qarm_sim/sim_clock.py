"""The sim's clock: when a control period is stepped.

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
from typing import TYPE_CHECKING

from rclpy.clock import Clock, ClockType

from qarm_sim.recorder_supervisor import BACKLOG
from qarm_sim.ros_common import ns_to_stamp

if TYPE_CHECKING:
    from qarm_sim.sim_node import QArmSimNode


class SimClock:
    def __init__(self, node: QArmSimNode) -> None:
        self.node = node
        p = node.p
        self.lockstep = p["clock_mode"] == "lockstep"
        self.waiting_since = time.monotonic()
        self.held_since: float | None = None  # lockstep held for the recorder since (backpressure)
        self._held_said = 0.0
        self._end_reported = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            node.create_timer(0.1, self.lockstep_watch, clock=steady)
        else:
            self.tick_period = 1.0 / (p["control_rate_hz"] * p["real_time_factor"])
            self.last_tick = math.nan
            self.wall_timer = node.create_timer(self.tick_period, self.wall_tick, clock=steady)

    def at_end(self) -> bool:
        end = float(self.node.p["max_sim_time"])
        return end > 0.0 and self.node.twin.time >= end - 1e-12

    def _stopped(self) -> bool:
        return self.report_end() or not self.node.ready or self.node.paused

    def advance(self) -> None:
        """Lockstep: the latest state was answered; step one period."""
        node = self.node
        if node.paused or self.at_end() or not node.ready:
            return
        if self.held():
            return
        node.step_physics()
        node.publish_state()
        self.waiting_since = time.monotonic()

    def held(self) -> bool:
        """Lockstep backpressure: the recorder is over BACKLOG messages behind; step when it catches up."""
        node = self.node
        if not node.p["record_backpressure"] or node.recorder.backlog(node.published, node.recorder_taken) <= BACKLOG:
            if self.held_since is not None:
                self.held_since = None
                self.waiting_since = time.monotonic()
            return False
        if self.held_since is None:
            self.held_since = time.monotonic()
            node.counters["recorder_holds"] += 1
        return True

    def on_recorder_progress(self) -> None:
        if self.held_since is not None and not self.held():
            self.advance()

    def report_end(self) -> bool:
        """At max_sim_time: publish final diagnostics once (the counts a recorder must match)."""
        if not self.at_end():
            return False
        if not self._end_reported:
            self._end_reported = True
            self.node.publish_diagnostics(ns_to_stamp(self.node.twin.time_ns))
            self.node.get_logger().info(f"reached max_sim_time = {self.node.p['max_sim_time']} s: paused")
        return True

    def lockstep_watch(self) -> None:
        """Republish a state nobody answered; after the timeout, step torque-off."""
        if self._stopped():
            return
        node = self.node
        if self.held_since is not None:  # waiting for the recorder, not for a command
            waited = time.monotonic() - self.held_since
            if not node.recorder.alive():
                self.on_recorder_progress()
            elif waited > 2.0 and waited - self._held_said > 2.0:
                self._held_said = waited
                node.get_logger().warning(f"lockstep waits {waited:.0f} s for the recorder to take its messages: "
                                          "nothing is lost, the loop is slower")
            return
        self._held_said = 0.0
        waited = time.monotonic() - self.waiting_since
        if node.commands.got_first_command and waited > float(node.p["lockstep_timeout_s"]):
            node.counters["missed_commands"] += 1
            node.commands.problems("lockstep_timeout", "no command for the last state within lockstep_timeout_s")
            node.twin.torque_off()
            node.step_physics()
            node.publish_state()
            self.waiting_since = time.monotonic()
        elif waited > 0.2:
            node.publish_state(republish=True)

    def wall_tick(self) -> None:
        if self._stopped():
            return
        node, commands = self.node, self.node.commands
        now = time.monotonic()
        if now - self.last_tick > 1.5 * self.tick_period:
            # This tick is late (the sim itself was not scheduled): restart the period from now
            # rather than catch up, so the controller still gets a whole period to answer, as
            # on the hardware's clocked loop. Sim time stays exact; wall time slips.
            node.counters["overrun_ticks"] += 1
            self.wall_timer.reset()
        self.last_tick = now
        if commands.last_cmd_stamp != node.twin.time_ns:
            commands.take_waiting()
        if commands.last_cmd_stamp != node.twin.time_ns:
            # Before the first command the controller is not running yet: counted apart.
            node.counters["late_commands" if commands.got_first_command else "ticks_before_first_command"] += 1
        node.step_physics()
        node.publish_state()
