"""Named gain sets: config/ehgo_paper.yaml, ehgo_tuned.yaml, robust.yaml, ehgo_robust.yaml, or any params file,
and every value the controller node holds with one of them (defaults + the file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ehgo_control.control.baselines import default_pid_values
from ehgo_control.control.gains import GainError, default_values
from qarm_ros.files import config_dir, config_file, params_file_values

GAINS_FILES = {"paper": "ehgo_paper.yaml", "tuned": "ehgo_tuned.yaml", "robust": "robust.yaml",
               "ehgo_robust": "ehgo_robust.yaml"}
NODE = "ehgo_controller"


def gains_path(gains: str) -> Path:
    """config/<file> for a named gain set (GAINS_FILES), else `gains` as a path to a params file,
    else a file of config/ by its name (cascade_robust.yaml)."""
    if gains in GAINS_FILES:
        return config_dir() / GAINS_FILES[gains]
    path = config_file(gains)
    if path.is_file():
        return path
    raise GainError(f"gains {gains!r}: neither {' nor '.join(GAINS_FILES)} nor a file (here or in config/)")


def file_values(path: Path) -> dict[str, Any]:
    """The controller node's section of a params file."""
    return params_file_values(path, NODE, GainError)


def gains_mode(gains: str) -> str:
    """The controller a gain set selects: its file's `mode` (config/robust.yaml: the best EHGO-family
    variant), else ehgo."""
    return str(file_values(gains_path(gains)).get("mode", "ehgo"))


def controller_values(gains: str) -> dict[str, Any]:
    """Every gain value the controller node would hold with the gain set `gains` (defaults + file)."""
    values: dict[str, Any] = {"observer_hold": "foh", **default_values(), **default_pid_values()}
    values.update(file_values(gains_path(gains)))
    return values
