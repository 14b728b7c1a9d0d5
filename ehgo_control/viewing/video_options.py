"""The command lines' video options (analyze_run, run_experiment, replay): parsed and checked here, with
no numpy or MuJoCo imported, so that a command starts its other work first; viewing.video renders."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

BACKENDS = ("egl", "osmesa")


class VideoError(RuntimeError):
    """Rendering or encoding failed; the message is one line that names the missing piece."""


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480); both even and at least 16 (H.264's yuv420p needs even sizes)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise VideoError(f"--size must be WIDTHxHEIGHT, got {text!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise VideoError(f"--size must be even and at least 16x16 (H.264), got {w}x{h}")
    return w, h


@dataclass(frozen=True)
class VideoOptions:
    """What the command lines' video options ask for; `out` None: video.mp4 in the run's folder."""

    out: Path | None = None
    fps: float = 30.0
    size: tuple[int, int] = (640, 480)
    start: float | None = None
    end: float | None = None
    backend: str = "auto"
    progress: bool = True


def add_video_options(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("video (MuJoCo offscreen, from ground_truth)")
    g.add_argument("--video", action="store_true", help="render RUN/video.mp4 (or --video-out)")
    g.add_argument("--video-out", type=Path, default=None, help="video file, .mp4 (H.264) or .gif")
    g.add_argument("--fps", type=float, default=30.0, help="frames per second of sim time (default 30)")
    g.add_argument("--size", default="640x480", help="WIDTHxHEIGHT, even (default 640x480)")
    g.add_argument("--from", dest="video_from", type=float, default=None, help="first sim second drawn")
    g.add_argument("--to", dest="video_to", type=float, default=None, help="last sim second drawn")
    g.add_argument("--gl", default="auto", choices=("auto", *BACKENDS), help="auto (EGL, then OSMesa), egl or osmesa")


def video_options(args: argparse.Namespace, progress: bool = True) -> VideoOptions | None:
    """The parsed video options (sizes checked now, before any work), or None without --video."""
    if not args.video:
        return None
    return VideoOptions(args.video_out, args.fps, parse_size(args.size), args.video_from, args.video_to, args.gl,
                        progress)
