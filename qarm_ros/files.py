"""The package's YAML files: config/ (in a checkout or installed), ROS 2 params files, mappings; and
files replaced whole.

No rclpy: the ROS-free cores read their config files through here too.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any

import yaml

from qarm_ros.provenance import checkout

PACKAGE = "qarm_ehgo"


def config_dir() -> Path:
    """The checkout's config/ when run from one, else the installed share/qarm_ehgo/config."""
    root = checkout()
    if root is not None:
        return root / "config"
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / "config"
    except Exception:
        return Path(sys.prefix) / "share" / PACKAGE / "config"


def config_file(name: str | Path) -> Path:
    """`name` as a path where that file exists, else the file of config/ it names (robust.yaml,
    tuning/pid_speed.yaml) where that exists, else `name` as given (for the caller to refuse)."""
    path = Path(name)
    if path.is_file():
        return path
    inside = config_dir() / path
    return inside if not path.is_absolute() and inside.is_file() else path


def key_text(key: Any) -> str:
    """A YAML key as an error message shows it: as written when it is a plain name, else quoted (one line)."""
    return str(key) if str(key).isidentifier() else repr(str(key))


def yaml_mapping(path: Any, error: type[Exception], expected: str, known: Collection[str] | None = None
                 ) -> dict[Any, Any]:
    """The YAML mapping in file `path` ({} when the file is empty), or `error` with a one-line
    reason naming the file: unreadable, not YAML, not a mapping (`expected` says of what), or with
    keys that are not `known` (when given)."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise error(f"{path}: expected a mapping of {expected}")
    unknown = sorted(set(map(str, data)) - set(known)) if known is not None else []
    if unknown:
        raise error(f"{path}: unknown key(s) {unknown}; known: {sorted(known or ())}")
    return data


def params_file_values(path: Path, node: str, error: type[Exception] = ValueError) -> dict[str, Any]:
    """The ros__parameters a ROS 2 params file gives the node named `node` (any namespace, `/**/` too)."""
    data = yaml_mapping(path, error, "node names to ros__parameters")
    out: dict[str, Any] = {}
    for key, value in data.items():
        if str(key).rstrip("/").split("/")[-1] == node:
            params = value.get("ros__parameters", {}) if isinstance(value, dict) else None
            if not isinstance(params, dict):
                raise error(f"{path}: {key}: ros__parameters must be a mapping")
            out.update(params)
    return out


def params_file(node: str, params: dict[str, Any]) -> dict[str, Any]:
    """A params file's contents giving `node` (in any namespace) `params`."""
    return {f"/**/{node}": {"ros__parameters": params}}


def _params_files(argv: Sequence[str]) -> list[str]:
    files, ros_args = [], False
    it = iter(argv)
    for arg in it:
        if arg == "--ros-args":
            ros_args = True
        elif arg == "--":
            ros_args = False
        elif ros_args and arg == "--params-file":
            files.append(next(it, ""))
    return files


def check_params_files(argv: Sequence[str]) -> None:
    """Fail early, in one line (ValueError), on a missing or malformed --params-file."""
    for name in _params_files(argv):
        path = Path(name)
        if not name or not path.is_file():
            raise ValueError(f"parameters file not found: {name!r}")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            where = getattr(exc, "problem_mark", None)
            line = f" (line {where.line + 1})" if where is not None else ""
            raise ValueError(f"parameters file {name} is not valid YAML{line}") from None
        if not isinstance(data, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict) for v in data.values()
        ):
            raise ValueError(f"parameters file {name}: expected '<node name or /**>: ros__parameters: {{...}}'")


def replace_text(path: Path, text: str) -> None:
    """Write `path` whole or not at all: a .tmp beside it, then os.replace. On OSError (a full disk) the
    .tmp is removed, what was at `path` stays, and the error is raised."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
