"""ROS 2 message definitions and type hashes as rosbag2's MCAP storage records them.

A schema is the root .msg text, then every dependency once, depth-first, each preceded
by a line of 80 '=' and 'MSG: pkg/Type'. Hashes (RIHS01_...) come from the
type-description JSON installed next to each .msg file.
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import cache
from pathlib import Path

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / "share" for p in prefixes]


@cache
def _interface_file(pkg: str, name: str, suffix: str) -> Path:
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise FileNotFoundError(f"no {pkg}/msg/{name}{suffix} under AMENT_PREFIX_PATH or {sys.prefix}")


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {type_name!r}")


CONSTANT = re.compile(r"^\S+\s+[A-Za-z_][A-Za-z0-9_]*\s*=")


def _dependencies(pkg: str, text: str) -> list[str]:
    deps: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or CONSTANT.match(line):
            continue
        base = re.sub(r"<=\d+$", "", re.sub(r"\[.*\]$", "", line.split()[0]))
        if base in PRIMITIVES:
            continue
        if base == "Header":
            deps.append("std_msgs/Header")
        elif "/" in base:
            deps.append(base)
        else:
            deps.append(f"{pkg}/{base}")
    return deps


def message_definition(type_name: str) -> str:
    """Full ros2msg schema text of `pkg/msg/Type`, dependencies included."""
    pkg, name = _split(type_name)
    root = _interface_file(pkg, name, ".msg").read_text()
    parts = [root]
    seen: set[str] = set()

    def visit(p: str, text: str) -> None:
        for dep in _dependencies(p, text):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dname = _split(dep)
            dtext = _interface_file(dpkg, dname, ".msg").read_text()
            parts.append(f"\n{SEPARATOR}\nMSG: {dpkg}/{dname}\n{dtext}")
            visit(dpkg, dtext)

    visit(pkg, root)
    return "".join(parts)


def type_hash(type_name: str) -> str:
    """RIHS01 hash of `pkg/msg/Type`, or '' when the JSON is not installed."""
    pkg, name = _split(type_name)
    try:
        data = json.loads(_interface_file(pkg, name, ".json").read_text())
    except FileNotFoundError:
        return ""
    full = f"{pkg}/msg/{name}"
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
