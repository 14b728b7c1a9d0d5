"""The paper's figures, redrawn from a recorded run (PNG, matplotlib without a display)."""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator, NullLocator

from ehgo_control.analysis.figure_names import FIGURES, check_names, figure_path
from ehgo_control.analysis.metrics import HIGH_FREQUENCY_HZ, power_spectrum
from ehgo_control.recording.run_data import MEASURED_ONLY, RunData
from qarm_sim.kinematics import tool_points

if TYPE_CHECKING:  # the readers: not needed to draw (a figure worker imports this module and no more)
    from ehgo_control.analysis.measure import Measured
    from ehgo_control.analysis.run import Run


TICKS = 4  # at most this many intervals between major ticks on a linear axis: ticks cost most of a figure
DPI = 110
PNG_LEVEL = 1  # zlib's fastest: a third of the default's encoding time for about 15 % larger files


def _m4(x: np.ndarray, y: np.ndarray, width_px: float) -> tuple[np.ndarray, np.ndarray]:
    """x, y reduced to the first, last, min and max sample of each pixel column (M4: Jugel et al., VLDB 2014,
    through tsdownsample), which a line drawn at that width shows the same as the whole series; all of it
    where the series is short, or without tsdownsample."""
    n_out = 4 * max(1, math.ceil(width_px))
    if len(x) <= 2 * n_out:
        return x, y
    try:
        from tsdownsample import M4Downsampler, NaNM4Downsampler  # optional: only for long series
    except ImportError:
        return x, y
    xc, yc = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float)
    sampler = NaNM4Downsampler() if np.isnan(yc).any() else M4Downsampler()
    i = sampler.downsample(xc, yc, n_out=n_out)
    return xc[i], yc[i]


def _series(ax: plt.Axes, x: np.ndarray, y: np.ndarray, *fmt: str, **kw: Any) -> None:
    """ax.plot of a time series, reduced by _m4 to the axis' width in pixels (its drawing costs what the
    pixels need, not what the run recorded)."""
    width = ax.bbox.width * DPI / ax.figure.dpi  # the axis in pixels of the saved file
    ax.plot(*_m4(x, y, width), *fmt, **kw)


def _save(fig: plt.Figure, path: Path) -> Path:
    """A fixed layout (no tight-layout pass: it cost a third of the drawing) with few ticks, then the file."""
    for a in fig.axes:
        for axis in (a.xaxis, a.yaxis):
            locator = axis.get_major_locator()
            if isinstance(locator, MaxNLocator):
                locator.set_params(nbins=TICKS)
    w, h = fig.get_size_inches()  # margins in inches: the labels' room whatever the figure's size
    fig.subplots_adjust(left=0.85 / w, right=1.0 - 0.25 / w, bottom=0.6 / h, top=1.0 - 0.7 / h, hspace=0.35,
                        wspace=0.35)
    try:
        fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": PNG_LEVEL})
    except OSError:
        path.unlink(missing_ok=True)  # no half-written file (a full disk): the caller says what is missing
        raise
    finally:
        plt.close(fig)
    return path


def warm_up() -> None:
    """Draw a small figure to memory: the fonts, the mathtext of log labels and the PNG writer are then loaded."""
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.semilogy([1.0, 2.0], [1e-3, 1e1])
    ax.set(title="t", xlabel="x")
    fig.savefig(io.BytesIO(), format="png", dpi=40)
    plt.close(fig)


def _mark_parameter_changes(axes: list, run: RunData) -> None:
    """A dotted line, labelled once, at the sim time of each runtime parameter change."""
    t0 = float(run.t[0]) if len(run.t) else 0.0
    for i, c in enumerate(run.parameter_changes):
        for a in axes:
            a.axvline(c["sim_time"] - t0, color="C3", ls=":", lw=1.0)
        axes[0].annotate(f"{c['name']} = {c['value']}", (c["sim_time"] - t0, 1.0), xycoords=("data", "axes fraction"),
                         fontsize=7, color="C3", rotation=90, va="top", ha="right")
        if i > 20:
            break


@dataclass
class _Ctx:
    """What every figure of a run needs, computed once."""

    run: RunData
    sigma: np.ndarray
    title: str
    t: np.ndarray
    n: int
    p: np.ndarray
    pr: np.ndarray
    measured_only: bool
    arm: str
    q_name: str


def _fig3_path(c: _Ctx, path: Path) -> Path:
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ax[0].plot(c.pr[:, 0], c.pr[:, 1], "k--", label="desired")
    ax[0].plot(c.p[:, 0], c.p[:, 1], "C0", label=c.arm)
    ax[0].set(xlabel="x (m)", ylabel="y (m)", title="Fig. 3a: tool path", aspect="equal")
    ax[0].legend()
    _series(ax[1], c.t, np.linalg.norm(c.p - c.pr, axis=1) * 1000.0)
    ax[1].set(xlabel="t (s)", ylabel="|p - p_d| (mm)", title="Fig. 3b: tool-point error")
    fig.suptitle(c.title)
    return _save(fig, path)


def _fig4_joints(c: _Ctx, path: Path) -> Path:
    run, n, t = c.run, c.n, c.t
    fig, ax = plt.subplots(n + 1, 1, figsize=(9, 2.2 * (n + 1)), sharex=True)
    for k in range(n):
        _series(ax[k], t, run.r[:, k], "k--", label="r")
        _series(ax[k], t, run.q[:, k], "C0", label=c.q_name)
        ax[k].set(ylabel=f"{run.joints[k]} (rad)")
        ax[k].legend(loc="upper right")
        _series(ax[n], t, run.q[:, k] - run.r[:, k], label=run.joints[k])
    ax[n].set(xlabel="t (s)", ylabel=f"{c.q_name.split()[0]} - r (rad)")
    ax[n].legend(loc="upper right")
    ax[0].set_title(f"Fig. 4: joint tracking - {c.title}")
    _mark_parameter_changes(list(ax), run)
    return _save(fig, path)


def _fig5_estimates(c: _Ctx, path: Path) -> Path:
    run, n, t = c.run, c.n, c.t
    fig, ax = plt.subplots(2, n, figsize=(4 * n, 6), sharex=True, squeeze=False)
    for k in range(n):
        _series(ax[0][k], t, run.qd[:, k], "k", lw=1, label="speed reading" if c.measured_only else "true")
        _series(ax[0][k], t, run.eta2[:, k], "C1--", lw=1, label="eta2_hat")
        ax[0][k].set(title=run.joints[k], ylabel="velocity (rad/s)")
        if not c.measured_only:
            _series(ax[1][k], t, c.sigma[:, k], "k", lw=0.8, label="true sigma")
        _series(ax[1][k], t, run.sigma_hat[:, k], "C3--", lw=1, label="sigma_hat")
        ax[1][k].set(xlabel="t (s)", ylabel="sigma (rad/s^2)")
    ax[0][0].legend()
    ax[1][0].legend()
    fig.suptitle(f"Fig. 5: observer estimates - {c.title}")
    return _save(fig, path)


def _fig6_xy(c: _Ctx, path: Path) -> Path:
    t = c.t
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, name in enumerate(("x", "y")):
        _series(ax[i], t, c.pr[:, i], "k--", label="desired")
        _series(ax[i], t, c.p[:, i], "C0", label=c.arm)
        ax[i].set(ylabel=f"{name} (m)")
        ax[i].legend(loc="upper right")
        _series(ax[2], t, (c.p[:, i] - c.pr[:, i]) * 1000.0, label=f"{name} error")
    ax[2].set(xlabel="t (s)", ylabel="error (mm)")
    ax[2].legend()
    ax[0].set_title(f"Fig. 6: x and y - {c.title}")
    return _save(fig, path)


def _fig8_control(c: _Ctx, path: Path) -> Path:
    run, n, t = c.run, c.n, c.t
    fig, ax = plt.subplots(n, 3, figsize=(15, 2.4 * n), squeeze=False, sharex="col")
    f, pxx = power_spectrum(run.u, 1.0 / run.period_s)
    for k in range(n):
        _series(ax[k][0], t, run.u_raw[:, k], "C7", lw=0.8, label="Gamma (11)")
        _series(ax[k][0], t, run.u[:, k], "C0", lw=1, label="u sent (19)")
        ax[k][0].set(ylabel=f"u {run.joints[k]}")
        _series(ax[k][1], t, run.sigma_hat[:, k], "C3", lw=1)
        ax[k][1].set(ylabel="sigma_hat")
        _series(ax[k][2], f[1:], np.maximum(pxx[1:, k], 1e-12), "C0", lw=0.8)
        ax[k][2].set_yscale("log")
        ax[k][2].yaxis.set_minor_locator(NullLocator())
        ax[k][2].axvline(HIGH_FREQUENCY_HZ, color="C7", ls="--", lw=0.8)
        ax[k][2].set(ylabel="PSD of u (1/Hz)")
    ax[0][0].legend(loc="upper right")
    ax[0][2].set_title(f"spectrum of u (dashed: {HIGH_FREQUENCY_HZ:g} Hz)")
    ax[n - 1][0].set(xlabel="t (s)")
    ax[n - 1][1].set(xlabel="t (s)")
    ax[n - 1][2].set(xlabel="f (Hz)")
    ax[0][0].set_title(f"Fig. 8: control signals - {c.title}")
    return _save(fig, path)


DRAW: dict[str, Callable[[_Ctx, Path], Path]] = {
    "fig3_path": _fig3_path, "fig4_joints": _fig4_joints, "fig5_estimates": _fig5_estimates, "fig6_xy": _fig6_xy,
    "fig8_control": _fig8_control}
assert tuple(DRAW) == FIGURES


def draw(run: RunData, sigma: np.ndarray, out: Path, title: str,
         which: Sequence[str] = FIGURES) -> dict[str, str]:
    """The paper's Fig. 3 (path and its error), 4 (joints), 5 (estimates), 6 (x and y) and 8 (control),
    those of `which` (names of analysis.figure_names.FIGURES), from a run's data and its true sigma (eq. 3)."""
    out.mkdir(parents=True, exist_ok=True)
    measured_only = run.angles == MEASURED_ONLY  # a real arm's run: no ground truth
    arm, q_name = ("arm (measured)", "y (measured)") if measured_only else ("twin", "q")
    if measured_only:
        title = f"{title} - errors from the measured angles"
    which = check_names(which)
    c = _Ctx(run, sigma, title, run.t - run.t[0], min(3, len(run.joints)), tool_points(run.q), tool_points(run.r),
             measured_only, arm, q_name)
    return {name: str(DRAW[name](c, figure_path(out, name))) for name in which}


def draw_all(loaded: Run, measured: Measured, out: Path, title: str,
             which: Sequence[str] = FIGURES) -> dict[str, str]:
    """`draw` for a loaded and measured run."""
    return draw(loaded.data, measured.sigma, out, title, which)


def draw_comparison(runs: list[tuple[str, RunData]], out: Path) -> dict[str, str]:
    """Overlaid tool-point and joint errors of several runs."""
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for label, run in runs:
        t = run.t - run.t[0]
        ee = np.linalg.norm(tool_points(run.q) - tool_points(run.r), axis=1)
        _series(ax[0], t, ee * 1000.0, lw=1, label=label)
        _series(ax[1], t, np.max(np.abs(run.q[:, :3] - run.r[:, :3]), axis=1), lw=1, label=label)
    ax[0].set(ylabel="tool error (mm)", yscale="log")
    ax[1].set(xlabel="t (s)", ylabel="max joint error (rad)", yscale="log")
    ax[0].legend(fontsize=7)
    return {"comparison": str(_save(fig, out / "comparison.png"))}
