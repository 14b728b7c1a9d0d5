"""Recorded runs as Python objects and pandas frames: the package's API for a user's own tools.

    from ehgo_control.analysis.runs import load_run, load_runs
    run = load_run("runs/<run>")
    run.frame()      # a DataFrame on the sim's time base (index t_s): one column per signal and joint
    run.metrics      # what metrics.json holds (the same code as analyze_run)
    run.info         # scenario, controller, gains, clock, arm, commit, ...
    run.segments     # how many segments (a reset starts one) and which was analysed
    load_runs("runs/sweep").groupby("run")   # every run of a folder as one long frame, keyed by run

Built on the package's reader (recording.bag_reader, through analysis.run.load) and its metrics
(analysis.measure). Columns are named `<signal>.<joint>` (per joint) or `<signal>` (per sample),
the unit in the signal's name; COLUMNS says what each holds and where it comes from. A column
exists only when its source was recorded: a real arm's run (no ground truth) has no true angles,
no true sigma and no true tool error; a controller of the user's that publishes only its command
has no observer columns.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ehgo_control.analysis.measure import Measured, measure
from ehgo_control.analysis.run import Run, load
from ehgo_control.recording.mcap_files import RunReadError
from ehgo_control.recording.run_data import MEASURED_ONLY
from qarm_sim.kinematics import tool_points


@dataclass(frozen=True)
class Column:
    name: str  # the signal's name, its unit last
    meaning: str
    source: str  # topic.meaning it is read from, or how it is computed
    twin_only: bool = False  # needs the ground truth


# Per joint (one column per arm joint, `<name>.<joint>`), then per sample.
JOINT_COLUMNS: tuple[Column, ...] = (
    Column("y_rad", "encoder angle (12-bit)", "joint_states.position"),
    Column("speed_rad_s", "the servo's speed reading", "joint_states.velocity"),
    Column("current_A", "motor current", "joint_states.effort"),
    Column("q_rad", "true angle", "ground_truth.positions", twin_only=True),
    Column("qd_rad_s", "true speed", "ground_truth.velocities", twin_only=True),
    Column("qdd_mean_rad_s2", "mean true acceleration over the period ending at t", "ground_truth.accelerations",
           twin_only=True),
    Column("r_rad", "reference r1", "reference.positions"),
    Column("r_dot_rad_s", "reference r1_dot", "reference.velocities"),
    Column("r_ddot_rad_s2", "reference r1_ddot", "reference.accelerations"),
    Column("e1_rad", "e1 = eta1_hat - r1 (eq. 11)", "controller_state.positions"),
    Column("e2_rad_s", "e2 = eta2_hat - r2, r2 = -alpha1 e1 + r1_dot (eq. 11)", "controller_state.velocities"),
    Column("u_raw", "Gamma of eq. 11 before the saturation", "controller_state.accelerations"),
    Column("u", "u sent (after eq. 19); duty v = xi u", "controller_state.effort (or joint_effort_cmd.effort)"),
    Column("duty", "duty applied over the period ending at t, v = xi (u + delta), clipped", "pwm_duty.effort"),
    Column("eta1_rad", "observer eta1_hat (eq. 16)", "observer_state.position"),
    Column("eta2_rad_s", "observer eta2_hat (eq. 17)", "observer_state.velocity"),
    Column("sigma_hat_rad_s2", "observer sigma_hat (eq. 18)", "observer_state.effort"),
    Column("sigma_true_rad_s2", "true sigma = qdd - u/mu (eq. 3), as the analysis computes it", "ground_truth, u",
           twin_only=True),
)
SAMPLE_COLUMNS: tuple[Column, ...] = (
    Column("tool_{x,y,z}_m", "true tool point (FK of q)", "FK(q)", twin_only=True),
    Column("tool_measured_{x,y,z}_m", "tool point of the measured angles", "FK(y)"),
    Column("tool_ref_{x,y,z}_m", "tool point of the reference", "FK(r)"),
    Column("ee_error_m", "|FK(q) - FK(r)|, the analysis's tool error", "FK", twin_only=True),
    Column("ee_error_measured_m", "|FK(y) - FK(r)|, a real arm's tool error", "FK"),
)
COLUMNS = JOINT_COLUMNS + SAMPLE_COLUMNS
# Where the per-joint signals are in RunData: an attribute, or (topic, meaning) of RunData.signals.
_SOURCES: dict[str, Any] = {
    "y_rad": "y", "speed_rad_s": ("joint_states", "speed"), "current_A": ("joint_states", "current"),
    "q_rad": "q", "qd_rad_s": "qd", "qdd_mean_rad_s2": "qdd_prev", "r_rad": "r", "r_dot_rad_s": "r_dot",
    "r_ddot_rad_s2": "r_ddot", "e1_rad": "e1", "e2_rad_s": "e2", "u_raw": "u_raw", "u": "u",
    "duty": ("pwm_duty", "duty"), "eta1_rad": "eta1", "eta2_rad_s": "eta2", "sigma_hat_rad_s2": "sigma_hat",
}
_NEEDS = {"e1_rad": "controller_state", "e2_rad_s": "controller_state", "eta1_rad": "observer_state",
          "eta2_rad_s": "observer_state", "sigma_hat_rad_s2": "observer_state"}


class RecordedRun:
    """One recorded run (a folder or an .mcap file), read once."""

    def __init__(self, run: Run, measured: Measured | None = None) -> None:
        self.run = run
        self.data = run.data
        self.path = run.folder
        if measured is not None:
            self.__dict__["measured"] = measured  # the cached_property's slot: measured once

    @property
    def has_ground_truth(self) -> bool:
        return self.data.angles != MEASURED_ONLY

    @cached_property
    def measured(self) -> Measured:
        return measure(self.run)

    @property
    def metrics(self) -> dict[str, Any]:
        """What metrics.json holds, computed by the code analyze_run runs."""
        return self.measured.values

    @property
    def info(self) -> dict[str, Any]:
        """What the recording says of the run: scenario, controller, gains, clock, arm, commit, ..."""
        ri, r = self.data.run_info, self.run
        return {"path": str(self.path), "scenario": r.scenario, "controller": r.controller, "gains": r.gains_name,
                "clock": r.clock_mode, "arm": ri.get("arm", "sim"), "git_commit": ri.get("git_commit", ""),
                "duration_s": float(self.data.t[-1] - self.data.t[0]), "transient_s": r.transient_s,
                "ground_truth": self.has_ground_truth, "joints": list(self.data.joints), "period_s": r.period_s,
                "runner": ri.get("runner", "")}

    @property
    def segments(self) -> dict[str, Any]:
        """How many segments of sim time the bag holds (a reset starts one); the last is the one read."""
        return {"count": self.data.segments, "analysed": self.metrics["analysed_segment"],
                "parameter_changes": list(self.data.parameter_changes)}

    def _joint_signal(self, name: str) -> np.ndarray | None:
        d, src = self.data, _SOURCES.get(name)
        if name == "sigma_true_rad_s2":
            return self.measured.sigma
        if isinstance(src, tuple):
            topic, meaning = src
            return d.signals.get(topic, {}).get(meaning)
        needs = _NEEDS.get(name)
        if needs is not None and needs not in d.signals:
            return None
        return np.asarray(getattr(d, str(src)))

    def frame(self) -> pd.DataFrame:
        """The run's samples on the sim's time base (index `t_s`, from the run's first sample)."""
        d = self.data
        cols: dict[str, np.ndarray] = {}
        for c in JOINT_COLUMNS:
            if c.twin_only and not self.has_ground_truth:
                continue
            values = self._joint_signal(c.name)
            if values is None:
                continue
            for k, joint in enumerate(d.joints):
                cols[f"{c.name}.{joint}"] = values[:, k]
        points = {"tool_measured": tool_points(d.y), "tool_ref": tool_points(d.r)}
        if self.has_ground_truth:
            points = {"tool": tool_points(d.q), **points}
        for stem, p in points.items():
            for i, axis in enumerate("xyz"):
                cols[f"{stem}_{axis}_m"] = p[:, i]
        if self.has_ground_truth:
            cols["ee_error_m"] = np.linalg.norm(points["tool"] - points["tool_ref"], axis=1)
        cols["ee_error_measured_m"] = np.linalg.norm(points["tool_measured"] - points["tool_ref"], axis=1)
        index = pd.Index(d.t - d.t[0], name="t_s")  # as the metrics select their samples
        return pd.DataFrame(cols, index=index)


def load_run(path: Path | str, transient_s: float | None = None) -> RecordedRun:
    """A recorded run: a run folder or its .mcap file. RunReadError when it cannot be read."""
    return RecordedRun(load(path, transient_s))


def run_folders(folder: Path | str) -> list[Path]:
    """The run folders under `folder` (any depth): those holding an .mcap bag, sorted."""
    root = Path(folder)
    return sorted({p.parent for p in root.rglob("*.mcap") if "recovered" not in p.parts})


def load_runs(folder: Path | str) -> pd.DataFrame:
    """Every run under `folder` as one long frame: columns run (its folder, relative), scenario, controller,
    gains, t_s, then the run's own columns (a column a run lacks is NaN in its rows). Unreadable runs are
    skipped with a one-line note; RunReadError when none can be read."""
    root = Path(folder)
    parts = []
    for path in run_folders(root):
        try:
            rec = load_run(path)
        except RunReadError as exc:
            print(f"load_runs: skipped {path}: {exc}")
            continue
        info = rec.info
        df = rec.frame().reset_index()
        df.insert(0, "gains", info["gains"])
        df.insert(0, "controller", info["controller"])
        df.insert(0, "scenario", info["scenario"])
        df.insert(0, "run", str(path.relative_to(root)) if path != root else path.name)
        parts.append(df)
    if not parts:
        raise RunReadError(f"{root}: no readable run")
    return pd.concat(parts, ignore_index=True)
