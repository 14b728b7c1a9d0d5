"""The arm node's dead man: a small process, started by the arm's node (`qarm_hil`) in a session of its own,
that holds the arm when the node dies.

It costs the loop nothing per period but a few stores into shared memory: the node keeps one end of a
pipe open and, each period, writes its heartbeat (the time, and a twin board's physical state) into a
memory-mapped file (`Mirror`). A killed node's pipe closes at once (the kernel closes it), and the
supervisor then takes the board over: it opens the real card (which the dead node's process released),
or restores its own twin board, made ahead, to the mirrored state, and writes the hold: the goals at the
angles read now, zero PWM, then every joint in position mode; said once with the cause and with how long
after the node's last heartbeat. It keeps reading the board while it holds (a twin board steps its arm
when read), says how far the arm moved in the next 2 s, and holds until stopped (SIGTERM; the twin board's
after `--linger-s`). A node that ends cleanly says so on the pipe, and the supervisor ends with it.

No ROS. Run as `python -m qarm_sim.hil.supervisor ...`; `Supervised.start` starts it.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qarm_sim.disturbance import Disturbance
from qarm_sim.hil import channels as ch
from qarm_sim.hil.backend import HILArm
from qarm_sim.hil.board import BoardError, open_board, twin_board_factory
from qarm_sim.hil.safety import SafetyLimits
from qarm_sim.specs import N_ARM

POLL_S = 0.002  # one control period at 500 Hz: how often a holding supervisor reads the board
WATCH_AFTER_HOLD_S = 2.0  # how long the arm is watched after the hold (said in the log)
START_TIMEOUT_S = 30.0  # the supervisor of a twin board imports MuJoCo and makes its twin before it is ready
CLEAN = b"closed"  # what a node that closed its card writes on the pipe before it ends
READY = "ready"  # the supervisor's first line once it can take over
READ_ANGLES = np.array(ch.READ_POSITION[:N_ARM], dtype=np.int32)
GOALS_AND_PWM = np.array([*ch.WRITE_POSITION, *ch.WRITE_PWM], dtype=np.int32)
MIRROR_SLOTS = 2  # a heartbeat is written to the slot after the last one: one slot is always whole


class Mirror:
    """The node's heartbeat in a memory-mapped file: per slot, a sequence number (odd while written), the
    time (CLOCK_MONOTONIC, the same in every process) and the state (a twin board's, or nothing)."""

    def __init__(self, path: Path, size: int, create: bool) -> None:
        self.path, self.size = path, size
        if create:
            np.zeros(MIRROR_SLOTS * (size + 2)).tofile(path)
        self.data = np.memmap(path, dtype=np.float64, mode="r+", shape=(MIRROR_SLOTS, size + 2))
        self._seq = 0.0  # the last whole heartbeat's number (the writer's own count)

    def beat(self, state: np.ndarray | None = None) -> None:
        row = self.data[int(self._seq / 2) % MIRROR_SLOTS]
        row[0] = self._seq + 1.0
        row[1] = time.monotonic()
        if state is not None:
            row[2:2 + len(state)] = state
        self._seq += 2.0
        row[0] = self._seq

    def last(self) -> tuple[float, np.ndarray] | None:
        """The newest whole heartbeat: (its time, its state); None before the first."""
        whole = [r for r in np.array(self.data) if r[0] > 0 and int(r[0]) % 2 == 0]
        if not whole:
            return None
        row = max(whole, key=lambda r: r[0])
        return float(row[1]), row[2:]


class Holder:
    """Holds the arm on an opened card: the real arm's backend on it, whose start is the hold (the goals at
    the angles read now, zero PWM, every joint in position mode); then a read every period, and once, how
    far the arm moved."""

    def __init__(self, card: Any, error: type[Exception], options_length: int, board: str,
                 say: Callable[[str], None], now: Callable[[], float] = time.monotonic) -> None:
        self.say, self.now = say, now
        angles = np.zeros(N_ARM)  # the goal registers first: the dead node's may hold an angle far from here
        card.read(None, 0, None, 0, None, 0, READ_ANGLES, N_ARM, None, None, None, angles)
        card.write(None, 0, None, 0, None, 0, GOALS_AND_PWM, 2 * N_ARM, None, None, None,
                   np.r_[angles, np.zeros(N_ARM)])
        self.arm = HILArm(card, error, options_length, board, ["position"] * N_ARM, [1.0] * N_ARM, Disturbance(),
                          SafetyLimits(), 1.0 / POLL_S, lambda _level, text: say(text), now=now)
        self.held_at = now()
        self.start = self.arm.measure().position.copy()
        self._most: np.ndarray | None = np.zeros(N_ARM)

    def tick(self) -> None:
        """A period of the hold: read the board; once, WATCH_AFTER_HOLD_S after the hold, say how far it moved."""
        self.arm.idle()
        if self._most is None:
            return
        self._most = np.maximum(self._most, np.abs(self.arm.measure().position - self.start))
        if self.now() - self.held_at >= WATCH_AFTER_HOLD_S:
            self.say(f"held for {WATCH_AFTER_HOLD_S} s: each joint moved at most {np.round(self._most, 4).tolist()} "
                     f"rad (max {float(np.max(self._most)):.4f})")
            self._most = None


@dataclass
class Supervised:
    """The node's side: the supervisor process, the pipe's write end, and the heartbeat's mirror."""

    proc: subprocess.Popen[bytes]
    fd: int
    mirror: Mirror
    log: Path
    twin: bool

    @classmethod
    def start(cls, board: str, identifier: str, twin: Mapping[str, Any], state_size: int, log: Path | None,
              linger_s: float) -> Supervised:
        """Start the supervisor of a board and wait until it can take over (BoardError if it cannot)."""
        folder = Path(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir())
        stem = folder / f"qarm_hil_supervisor_{os.getpid()}_{time.monotonic_ns()}"
        log = log or stem.with_suffix(".log")
        mirror = Mirror(stem.with_suffix(".mirror"), state_size, create=True)
        read_end, write_end = os.pipe()
        cmd = [sys.executable, "-m", "qarm_sim.hil.supervisor", "--fd", str(read_end), "--board", board,
               "--identifier", identifier, "--twin", json.dumps(dict(twin)), "--mirror", str(mirror.path),
               "--size", str(state_size), "--linger-s", str(linger_s), "--log", str(log)]
        with open(log, "ab") as out:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                    pass_fds=(read_end,), start_new_session=True)  # it outlives the node
        os.close(read_end)
        end = time.monotonic() + START_TIMEOUT_S
        while READY not in log.read_text():
            if proc.poll() is not None or time.monotonic() > end:
                proc.kill()
                last = log.read_text().strip().splitlines()[-1:] or ["no output"]
                raise BoardError(f"the board's supervisor did not start: {last[0]} (its log: {log})")
            time.sleep(0.02)
        return cls(proc, write_end, mirror, log, board == "twin")

    def beat(self, card: Any) -> None:
        """One period: the heartbeat (and a twin board's state)."""
        self.mirror.beat(card.state() if self.twin else None)

    def closed(self) -> None:
        """The node closed the card: the supervisor ends, holding nothing."""
        try:
            os.write(self.fd, CLEAN)
        finally:
            os.close(self.fd)
        self.proc.wait(10)


def _take_over(args: argparse.Namespace, twin: tuple[Any, type[Exception], int] | None,
               say: Callable[[str], None]) -> Holder | None:
    """The node died: the board, opened (real) or restored (twin), and held."""
    beat = Mirror(args.mirror, args.size, create=False).last()
    cause = "the arm's node is gone (" + (f"{time.monotonic() - beat[0]:.3f} s after its last heartbeat)" if beat
                                          else "before its first heartbeat)")
    try:
        if twin is not None:
            card, error, length = twin
            if beat is not None:
                card.restore(beat[1])
        else:
            card, error, length = open_board(args.board, args.identifier)
        holder = Holder(card, error, length, args.board, say)
    except Exception as exc:  # whatever the board raised, the one thing left is to say so
        say(f"{cause}, and the board cannot be opened to hold the arm: {exc}; use the arm's E-stop")
        return None
    say(f"{cause}: every joint held in position mode at its present angles {np.round(holder.start, 4)}")
    return holder


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="qarm_hil_supervisor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fd", type=int, required=True, help="the pipe's read end; its close is the node's death")
    ap.add_argument("--board", required=True)
    ap.add_argument("--identifier", required=True)
    ap.add_argument("--twin", default="{}", help="board twin: JSON of the twin board's make-up")
    ap.add_argument("--mirror", type=Path, required=True)
    ap.add_argument("--size", type=int, required=True)
    ap.add_argument("--linger-s", type=float, default=0.0, help="after a hold, close the card after this long "
                                                                   "(0: hold until SIGTERM)")
    ap.add_argument("--log", type=Path, help="the file this process writes to: removed at the end unless it held")
    args = ap.parse_args(argv)

    def say(text: str) -> None:
        print(f"[supervisor {time.strftime('%H:%M:%S')}] {text}", flush=True)

    stop: list[str] = []
    signal.signal(signal.SIGTERM, lambda *_a: stop.append("SIGTERM"))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a terminal's Ctrl-C is the node's to answer
    twin = None
    if args.board == "twin":  # made ahead, so that the take-over is a restore, not a start-up
        from qarm_sim.hil import twin_board  # MuJoCo behind the channels: for a twin board only

        twin = (twin_board_factory(json.loads(args.twin))(), twin_board.HILError, twin_board.MAX_STRING_LENGTH)
        twin[0].open(ch.CARD, args.identifier)
    say(f"{READY}: pid {os.getpid()} holds the {args.board} board {args.identifier!r} if its node dies")
    clean = False
    while not stop:
        ready, _w, _x = select.select([args.fd], [], [], 0.5)
        if ready:
            clean = os.read(args.fd, 64) == CLEAN
            break
    holder = None if clean or stop else _take_over(args, twin, say)
    while holder is not None and not stop:
        time.sleep(POLL_S)
        holder.tick()
        if args.linger_s > 0 and time.monotonic() - holder.held_at > args.linger_s:
            stop.append(f"no one came within --linger-s {args.linger_s} s")
    if holder is not None:
        say(f"stopped ({stop[0]}): the card closes with every joint held")
        holder.arm.close()
    args.mirror.unlink(missing_ok=True)
    if holder is None and args.log is not None:
        args.log.unlink(missing_ok=True)  # nothing happened that a user would look for
    return 0


if __name__ == "__main__":
    sys.exit(main())
