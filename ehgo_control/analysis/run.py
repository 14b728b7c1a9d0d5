"""The first stage of the analysis: a run, loaded once, with everything the later stages need.

`load(path)` reads the bag (recording.bag_reader) and parses, once, what the recording says of
the run: the scenario and its claims, the controller and its gains (recorded parameters over
the defaults), the sim's xi and disturbance, the circle's radius, the control period.
`Run.of(data)` does the same for samples held in memory (the test harness). The metrics, the
figures and the report take a Run; none of them reads parameters again.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehgo_control import scenarios
from ehgo_control.control.baselines import default_pid_values
from ehgo_control.control.gain_files import file_values, gains_path
from ehgo_control.control.gains import GAIN_NAMES, default_values, mu_of
from ehgo_control.recording.bag_reader import load_run
from ehgo_control.recording.run_data import RunData

PAPER_NOMINAL = {"joint_error_max_rad": 0.01, "ee_error_max_pct": 3.0}
PAPER_DISTURBED = {"joint_error_max_rad": 0.01, "ee_error_max_m": 0.01}
CONTROLLER = "ehgo_controller"
NAMED_BY_FILE = ("tuned", "paper")  # the gain files a recording's gains are recognised as


def controller_params(data: RunData) -> dict[str, Any]:
    """The controller's recorded parameters over the defaults (the shipped node's, or a node of the
    user's that uses the same `<joint>.<gain>` names); the defaults alone when none was recorded."""
    recorded = data.node_parameters(CONTROLLER)
    if recorded is None:
        recorded = next((p for p in data.parameters.values() if "base_joint.mu" in p), {})
    return {**default_values(), **default_pid_values(), **recorded}


def recorded_gains_name(params: dict[str, Any]) -> str:
    """A run's gains by the name of the config file they match (the recorder stores every node's
    parameters at start), else "recorded"."""
    for name in NAMED_BY_FILE:
        try:
            values = file_values(gains_path(name))
        except ValueError:
            continue
        if all(k in params and float(params[k]) == float(v) for k, v in values.items()
               if isinstance(v, int | float) and not isinstance(v, bool)):
            return name
    return "recorded"


@dataclass
class Run:
    """A recorded run's samples (`data`) and what the recording says of it."""

    data: RunData
    scenario: str
    transient_s: float
    claims: dict[str, float]
    controller: str
    gains_name: str
    controller_params: dict[str, Any]
    mu: np.ndarray
    saturation: np.ndarray
    xi: np.ndarray
    radius: float
    disturbed: bool
    clock_mode: str
    gain_values: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def period_s(self) -> float:
        return self.data.period_s

    @property
    def folder(self) -> Path:
        return self.data.path if self.data.path.is_dir() else self.data.path.parent

    @classmethod
    def of(cls, data: RunData, transient_s: float | None = None) -> Run:
        info = data.run_info
        name = info.get("scenario", "manual")
        scen = None
        with contextlib.suppress(scenarios.ScenarioError):
            scen = scenarios.load(name)
        transient = transient_s if transient_s is not None else float(
            info.get("transient_s", scen.transient_s if scen else 2.0))
        span = float(data.t[-1] - data.t[0])
        if transient >= span:
            transient = 0.5 * span  # a run shorter than the transient: score its second half
        ctl = controller_params(data)
        disturbed = any(bool(v) for v in data.arm_param("disturbance_enabled", [False]))
        claims = scen.claims if scen and scen.claims else (PAPER_DISTURBED if disturbed else PAPER_NOMINAL)
        return cls(
            data=data, scenario=name, transient_s=transient, claims=dict(claims),
            controller=info.get("controller", "ehgo"), gains_name=info.get("gains") or recorded_gains_name(ctl),
            controller_params=ctl, mu=mu_of(ctl, data.joints),
            saturation=np.array([float(ctl.get(f"{j}.saturation", math.inf)) for j in data.joints]),
            xi=np.array([float(v) for v in data.arm_param("xi", [1.0] * len(data.joints))]),
            radius=float(data.param("trajectory", "circle_radius", 0.1)), disturbed=disturbed,
            clock_mode=str(data.arm_param("clock_mode", "lockstep")),
            gain_values={j: {g: ctl.get(f"{j}.{g}") for g in GAIN_NAMES} for j in data.joints})


def load(path: Path | str, transient_s: float | None = None) -> Run:
    """Read a run folder (or .mcap file) and what its recording says of it."""
    return Run.of(load_run(path), transient_s)

