"""The arm's model files, packaged with qarm_sim: the MJCF the twin simulates and the URDF it
publishes (robot_description). No MuJoCo import: the recorder hashes the MJCF without it."""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path


def model_path() -> Path:
    """Path of the packaged MJCF."""
    return Path(str(resources.files("qarm_sim") / "models" / "qarm.xml"))


def model_hash(path: Path | None = None) -> str:
    """sha256 of the MJCF text, recorded with every run."""
    return hashlib.sha256((path or model_path()).read_bytes()).hexdigest()


def urdf_text() -> str:
    """The packaged URDF of the QArm."""
    return (resources.files("qarm_sim") / "models" / "qarm.urdf").read_text()
