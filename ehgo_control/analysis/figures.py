"""The paper's figures, redrawn from a recorded run (PNG, matplotlib without a display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ehgo_control.analysis.measure import Measured
from ehgo_control.analysis.metrics import HIGH_FREQUENCY_HZ, power_spectrum
from ehgo_control.analysis.run import Run
from ehgo_control.recording.run_data import MEASURED_ONLY, RunData
from qarm_sim.kinematics import tool_points


def _save(fig: plt.Figure, path: Path) -> Path:
    """A fixed layout (no tight-layout pass: it cost a third of the drawing), then the file."""
    w, h = fig.get_size_inches()  # margins in inches: the labels' room whatever the figure's size
    fig.subplots_adjust(left=0.85 / w, right=1.0 - 0.25 / w, bottom=0.6 / h, top=1.0 - 0.7 / h, hspace=0.35,
                        wspace=0.35)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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


def draw_all(loaded: Run, measured: Measured, out: Path, title: str) -> dict[str, str]:
    """Fig. 3 (path and its error), 4 (joints), 5 (estimates), 6 (x and y), 8 (control)."""
    run, sigma = loaded.data, measured.sigma
    out.mkdir(parents=True, exist_ok=True)
    p, pr = tool_points(run.q), tool_points(run.r)
    ee = np.linalg.norm(p - pr, axis=1)
    t = run.t - run.t[0]
    n = min(3, len(run.joints))
    files: dict[str, str] = {}
    measured_only = run.angles == MEASURED_ONLY  # a real arm's run: no ground truth
    arm, q_name = ("arm (measured)", "y (measured)") if measured_only else ("twin", "q")
    if measured_only:
        title = f"{title} - errors from the measured angles"

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ax[0].plot(pr[:, 0], pr[:, 1], "k--", label="desired")
    ax[0].plot(p[:, 0], p[:, 1], "C0", label=arm)
    ax[0].set(xlabel="x (m)", ylabel="y (m)", title="Fig. 3a: tool path", aspect="equal")
    ax[0].legend()
    ax[1].plot(t, ee * 1000.0)
    ax[1].set(xlabel="t (s)", ylabel="|p - p_d| (mm)", title="Fig. 3b: tool-point error")
    fig.suptitle(title)
    files["fig3_path"] = str(_save(fig, out / "fig3_path.png"))

    fig, ax = plt.subplots(n + 1, 1, figsize=(9, 2.2 * (n + 1)), sharex=True)
    for k in range(n):
        ax[k].plot(t, run.r[:, k], "k--", label="r")
        ax[k].plot(t, run.q[:, k], "C0", label=q_name)
        ax[k].set(ylabel=f"{run.joints[k]} (rad)")
        ax[k].legend(loc="upper right")
        ax[n].plot(t, run.q[:, k] - run.r[:, k], label=run.joints[k])
    ax[n].set(xlabel="t (s)", ylabel=f"{q_name.split()[0]} - r (rad)")
    ax[n].legend(loc="upper right")
    ax[0].set_title(f"Fig. 4: joint tracking - {title}")
    _mark_parameter_changes(list(ax), run)
    files["fig4_joints"] = str(_save(fig, out / "fig4_joints.png"))

    fig, ax = plt.subplots(2, n, figsize=(4 * n, 6), sharex=True, squeeze=False)
    for k in range(n):
        ax[0][k].plot(t, run.qd[:, k], "k", lw=1, label="speed reading" if measured_only else "true")
        ax[0][k].plot(t, run.eta2[:, k], "C1--", lw=1, label="eta2_hat")
        ax[0][k].set(title=run.joints[k], ylabel="velocity (rad/s)")
        if not measured_only:
            ax[1][k].plot(t, sigma[:, k], "k", lw=0.8, label="true sigma")
        ax[1][k].plot(t, run.sigma_hat[:, k], "C3--", lw=1, label="sigma_hat")
        ax[1][k].set(xlabel="t (s)", ylabel="sigma (rad/s^2)")
    ax[0][0].legend()
    ax[1][0].legend()
    fig.suptitle(f"Fig. 5: EHGO estimates - {title}")
    files["fig5_estimates"] = str(_save(fig, out / "fig5_estimates.png"))

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, name in enumerate(("x", "y")):
        ax[i].plot(t, pr[:, i], "k--", label="desired")
        ax[i].plot(t, p[:, i], "C0", label=arm)
        ax[i].set(ylabel=f"{name} (m)")
        ax[i].legend(loc="upper right")
        ax[2].plot(t, (p[:, i] - pr[:, i]) * 1000.0, label=f"{name} error")
    ax[2].set(xlabel="t (s)", ylabel="error (mm)")
    ax[2].legend()
    ax[0].set_title(f"Fig. 6: x and y - {title}")
    files["fig6_xy"] = str(_save(fig, out / "fig6_xy.png"))

    fig, ax = plt.subplots(n, 3, figsize=(15, 2.4 * n), squeeze=False)
    f, pxx = power_spectrum(run.u, 1.0 / run.period_s)
    for k in range(n):
        ax[k][0].plot(t, run.u_raw[:, k], "C7", lw=0.8, label="Gamma (11)")
        ax[k][0].plot(t, run.u[:, k], "C0", lw=1, label="u sent (19)")
        ax[k][0].set(ylabel=f"u {run.joints[k]}")
        ax[k][1].plot(t, run.sigma_hat[:, k], "C3", lw=1)
        ax[k][1].set(ylabel="sigma_hat")
        ax[k][2].semilogy(f[1:], np.maximum(pxx[1:, k], 1e-12), "C0", lw=0.8)
        ax[k][2].axvline(HIGH_FREQUENCY_HZ, color="C7", ls="--", lw=0.8)
        ax[k][2].set(ylabel="PSD of u (1/Hz)")
    ax[0][0].legend(loc="upper right")
    ax[0][2].set_title(f"spectrum of u (dashed: {HIGH_FREQUENCY_HZ:g} Hz)")
    ax[n - 1][0].set(xlabel="t (s)")
    ax[n - 1][1].set(xlabel="t (s)")
    ax[n - 1][2].set(xlabel="f (Hz)")
    ax[0][0].set_title(f"Fig. 8: control signals - {title}")
    files["fig8_control"] = str(_save(fig, out / "fig8_control.png"))
    return files


def draw_comparison(runs: list[tuple[str, RunData]], out: Path) -> dict[str, str]:
    """Overlaid tool-point and joint errors of several runs."""
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for label, run in runs:
        t = run.t - run.t[0]
        ee = np.linalg.norm(tool_points(run.q) - tool_points(run.r), axis=1)
        ax[0].plot(t, ee * 1000.0, lw=1, label=label)
        ax[1].plot(t, np.max(np.abs(run.q[:, :3] - run.r[:, :3]), axis=1), lw=1, label=label)
    ax[0].set(ylabel="tool error (mm)", yscale="log")
    ax[1].set(xlabel="t (s)", ylabel="max joint error (rad)", yscale="log")
    ax[0].legend(fontsize=7)
    return {"comparison": str(_save(fig, out / "comparison.png"))}
