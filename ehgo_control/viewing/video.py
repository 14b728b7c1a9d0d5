"""A video of a recorded run: MuJoCo renders the arm offscreen from the true joint angles.

Frames are the recorded `ground_truth` angles at `fps` frames per second of sim time, with
the reference's tool path (FK of the joint reference, blue) and the true tool trace of the
last `trail_s` seconds (green) drawn in the scene. MP4 is H.264 (yuv420p, even sizes) and
GIF is palette-based, both through mediapy with imageio-ffmpeg's ffmpeg.

MuJoCo picks its OpenGL backend when it is first imported, so the frames are rendered in a
fresh (spawned) process with MUJOCO_GL set: EGL first, then OSMesa.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import queue
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ehgo_control.recording.run_data import RunData
from ehgo_control.viewing.video_options import BACKENDS, VideoError, VideoOptions
from qarm_sim.kinematics import tool_points
from qarm_sim.models import model_path

Vec = NDArray[np.float64]
LINE_PX_PER_WIDTH = 1.0 / 200.0  # line width in pixels per pixel of frame width (GL lines: cheap)
MAX_PATH_POINTS = 400


@dataclass(frozen=True)
class VideoJob:
    """What the rendering process needs: per frame the joint angles, and the two tool paths."""

    out: str
    q: Vec  # (frames, 4) true joint angles
    tool: Vec  # (frames, 3) true tool point
    reference: Vec  # (n, 3) reference tool path, at most MAX_PATH_POINTS
    fps: float
    width: int
    height: int
    trail_frames: int
    progress: bool


def frame_indices(t: Vec, fps: float, start: float | None = None, end: float | None = None) -> NDArray[np.int64]:
    """For each frame at fps of sim time within [start, end], the last sample at or before it."""
    if not fps > 0:
        raise VideoError(f"--fps must be > 0, got {fps}")
    lo = t[0] if start is None else max(float(start), t[0])
    hi = t[-1] if end is None else min(float(end), t[-1])
    if hi < lo:
        raise VideoError(f"no samples between {lo:.3f} and {hi:.3f} s")
    times = lo + np.arange(int(np.floor((hi - lo) * fps + 1e-9)) + 1) / fps
    return np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, len(t) - 1)


def tool_path(q: Vec) -> Vec:
    """The tool points of the rows of joint angles that are finite (NaN rows dropped)."""
    return tool_points(q[np.isfinite(q[:, :3]).all(axis=1)])


def job_for(run: RunData, out: Path, fps: float = 30.0, size: tuple[int, int] = (640, 480),
            start: float | None = None, end: float | None = None, trail_s: float = 8.0,
            progress: bool = True) -> VideoJob:
    idx = frame_indices(run.t, fps, start, end)
    q = run.q[idx]
    reference = tool_path(run.r)
    if len(reference) > MAX_PATH_POINTS:
        reference = reference[np.linspace(0, len(reference) - 1, MAX_PATH_POINTS).astype(int)]
    return VideoJob(str(out), q, tool_path(q), reference, float(fps), size[0], size[1],
                    max(1, round(trail_s * fps)), progress)


def _polyline(scene: Any, points: Vec, rgba: tuple[float, ...], width_px: float) -> None:
    """Add the path as GL line segments to a MuJoCo scene (capsules cost 6x more to draw)."""
    import mujoco

    pts = points[:: max(1, len(points) // MAX_PATH_POINTS)]
    colour = np.array(rgba, dtype=np.float32)
    for a, b in itertools.pairwise(pts):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), colour)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width_px, a, b)
        scene.ngeom += 1


def _studio_model() -> Any:
    """The twin's MJCF with a sky gradient and a brighter headlight, for pictures only."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(model_path()))
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.75, 0.82, 0.9], rgb2=[0.3, 0.35, 0.45], width=256, height=1536)
    model = spec.compile()
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.6
    return model


def _render(job: VideoJob) -> None:
    """In the rendering process: every frame, then the file."""
    import imageio_ffmpeg
    import mediapy
    import mujoco
    from tqdm import tqdm

    from qarm_sim.scene import REFERENCE_RGBA, TRACE_RGBA, ArmScene  # MuJoCo: here, after MUJOCO_GL is set

    arm = ArmScene(model=_studio_model())
    try:
        renderer = mujoco.Renderer(arm.model, job.height, job.width)
    except Exception as exc:
        raise _NoGL(f"{type(exc).__name__}: {_first_line(exc)}") from None
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (0.3, 0.1, 0.28)
    camera.distance, camera.azimuth, camera.elevation = 1.05, 135.0, -28.0
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    width_px = max(2.0, job.width * LINE_PX_PER_WIDTH)
    gif = job.out.lower().endswith(".gif")
    codec = "gif" if gif else "h264"
    bar = tqdm(total=len(job.q), desc="video", unit="frame", disable=not job.progress)
    with mediapy.VideoWriter(job.out, shape=(job.height, job.width), fps=job.fps, codec=codec,
                             encoded_format=None if gif else "yuv420p") as writer:
        for k, q in enumerate(job.q):
            arm.pose(q)
            renderer.update_scene(arm.data, camera=camera)
            _polyline(renderer.scene, job.reference, REFERENCE_RGBA, width_px)
            _polyline(renderer.scene, job.tool[max(0, k - job.trail_frames): k + 1], TRACE_RGBA, width_px)
            writer.add_image(renderer.render())
            bar.update()
    bar.close()
    renderer.close()


class _NoGL(RuntimeError):
    """This OpenGL backend does not work here: the next one is tried."""


def _first_line(exc: BaseException) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else ""


def _child(job: VideoJob, errors: Any) -> None:
    try:
        _render(job)
    except _NoGL as exc:
        errors.put(("gl", str(exc)))
        raise SystemExit(1) from None
    except Exception as exc:  # reported to the parent as one line
        errors.put(("video", f"{type(exc).__name__}: {_first_line(exc)}"))
        raise SystemExit(1) from None
    errors.put(("ok", ""))


def render(job: VideoJob, backend: str = "auto") -> str:
    """Render `job` with EGL, else OSMesa (or the one named); returns the backend used."""
    tried = BACKENDS if backend == "auto" else (backend,)
    if backend not in ("auto", *BACKENDS):
        raise VideoError(f"--gl must be auto, egl or osmesa, got {backend!r}")
    ctx = multiprocessing.get_context("spawn")
    failures = []
    for name in tried:
        saved = {k: os.environ.get(k) for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
        os.environ["MUJOCO_GL"] = os.environ["PYOPENGL_PLATFORM"] = name
        try:
            errors = ctx.Queue()
            proc = ctx.Process(target=_child, args=(job, errors))
            proc.start()
            proc.join()
            try:
                kind, message = errors.get(timeout=5)
            except queue.Empty:
                kind, message = "video", f"the rendering process died (exit code {proc.exitcode})"
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        if kind == "ok" and proc.exitcode == 0:
            return name
        if kind == "video":
            raise VideoError(f"video: {message}")
        failures.append(f"{name.upper()}: {message}")
    raise VideoError("video: no offscreen rendering worked (" + "; ".join(failures) + "): install Mesa's "
                     "libegl1 (EGL) or libosmesa6 (OSMesa), and PyOpenGL")


def write_video(run: RunData, folder: Path, options: VideoOptions) -> Path:
    """Render `run` into options.out (.mp4 or .gif), else folder/video.mp4; VideoError with a one-line reason."""
    out = options.out or folder / "video.mp4"
    out.parent.mkdir(parents=True, exist_ok=True)
    o = options
    render(job_for(run, out, o.fps, o.size, o.start, o.end, progress=o.progress), o.backend)
    return out
