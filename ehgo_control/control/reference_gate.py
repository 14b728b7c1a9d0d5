"""When a sample is computed, and with which reference: the controller node's waiting policy, pure.

A sample (a stamped measurement y) is computed at once when a received reference window
covers its stamp. Otherwise it may wait for one: always with `wait_for_reference`, and in
lockstep (or while the arm's clock mode is not known yet), where time stands still until
the loop is whole. On the wall clock time runs on, so a sample never waits longer than
WALL_WAIT_S (the arm's watchdog trips after 0.1 s). The newest sample waits; the wait is
timed from the first one that had to. Before any reference the present pose is held; when
the references stop, the last point is held with zero velocity and acceleration.

Time is passed in (monotonic seconds), so every rule is tested without ROS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from ehgo_control.control.reference_buffer import ReferenceBuffer, Window
from ehgo_control.control.types import Reference, Vec

WALL_WAIT_S = 0.04  # on the wall clock, the longest a sample waits for its reference
LOCKSTEP, WALL = "lockstep", "wall"


class Sample(NamedTuple):
    """A measurement to compute: its stamp, the angles y and, where the arm sent one, the speed reading."""

    stamp_ns: int
    y: Vec
    speed: Vec | None = None


@dataclass
class Pending:
    sample: Sample
    since: float  # when the first sample that had to wait arrived


@dataclass
class ReferenceGate:
    """The reference buffer and the rules of waiting for it.

    `say(level, text)` reports what people should know (info, warning), each kind once
    where the node said it once.
    """

    say: Callable[[str, str], None]
    wait_for_reference: bool = False
    reference_wait_s: float = 0.5
    topic: str = "reference"
    clock_mode: str | None = None  # the arm's clock (lockstep or wall) once it said
    refs: ReferenceBuffer = field(default_factory=ReferenceBuffer)
    pending: Pending | None = None
    wait_disabled: bool = False
    stale_reference: bool = False  # the trajectory went silent: its last point is held
    samples_before_first_reference: int = 0
    hold_ref: Reference | None = None
    _said: set[str] = field(default_factory=set)

    def _once(self, key: str, level: str, text: str) -> None:
        if key not in self._said:
            self._said.add(key)
            self.say(level, text)

    def learn_clock(self, mode: str) -> None:
        """The arm says how its clock runs (arm_info)."""
        if self.clock_mode == mode:
            return
        self.clock_mode = mode
        if mode == LOCKSTEP:
            self._once("lockstep", "info", "the sim runs in lockstep: each sample waits for its reference")

    def should_wait(self) -> bool:
        """Wait when told to, and in lockstep (or until the arm's clock mode is known)."""
        if self.wait_disabled:
            return False
        return self.wait_for_reference or self.clock_mode != WALL

    def add(self, window: Window) -> Sample | None:
        """A reference window arrived; the pending sample, if it now has its reference."""
        self.refs.add(window)
        if self.pending is not None and self.refs.covers(self.pending.sample.stamp_ns):
            out = self.pending.sample
            self.pending = None
            return out
        return None

    def sample(self, stamp_ns: int, y: Vec, now: float, speed: Vec | None = None) -> Sample | None:
        """A measurement arrived: the sample to compute now, or None while it waits (the newest one waits)."""
        if self.refs.covers(stamp_ns) or not self.should_wait() or self.stale_reference:
            return Sample(stamp_ns, y, speed)
        self.pending = Pending(Sample(stamp_ns, y, speed), self.pending.since if self.pending is not None else now)
        return self.check(now)

    def check(self, now: float) -> Sample | None:
        """The waiting sample, once it has waited its longest; else None."""
        if self.pending is None:
            return None
        if self.refs.empty:
            self._once("first_reference", "info", f"waiting for the first reference on {self.topic}")
            if self.clock_mode == LOCKSTEP:
                return None  # lockstep time stands still until the loop is whole: nothing is lost by waiting
        limit = self.reference_wait_s
        if self.clock_mode == WALL:  # time runs on: never wait as long as the sim's watchdog
            limit = min(limit, WALL_WAIT_S)
        if now - self.pending.since <= limit:
            return None
        out = self.pending.sample
        self.pending = None
        if self.clock_mode is None:
            self.clock_mode = WALL  # no arm said: do not wait on every sample
        if self.refs.empty:
            self.wait_disabled = True
            self.say("warning", "no reference arrived: holding the present pose until one does")
        return out

    def reference_for(self, stamp_ns: int, y: Vec) -> Reference:
        """The reference a sample is computed with: the window's, the held last point, or the present pose."""
        ref = self.refs.lookup(stamp_ns)
        if ref is not None:
            if self.stale_reference:
                self.say("info", "the reference is back")
                self.stale_reference = False
            self.wait_disabled = False
            return ref
        if not self.refs.starts_after(stamp_ns):
            if not self.stale_reference:
                self.stale_reference = True
                self.say("warning", "no reference covers this sample (the trajectory is silent): holding "
                                    "the last reference point, with zero velocity and acceleration")
            latest = self.refs.latest()
            assert latest is not None
            return latest
        self.samples_before_first_reference += 1
        self._once("holding", "info", "no reference yet: holding the present pose (samples_before_first_reference)")
        if self.hold_ref is None:
            self.hold_ref = Reference.hold(y)
        return self.hold_ref

    def restarted(self, y: Vec) -> None:
        """Time went backwards (the sim was reset): hold the new present pose until a reference covers it."""
        self.hold_ref = Reference.hold(y)
