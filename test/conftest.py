"""Test session set-up. DDS isolation (own domain id, localhost only) comes from the package's
pytest plugin (ehgo_control/testing/plugin.py), loaded through its pytest11 entry point."""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    if not config.pluginmanager.has_plugin("qarm_ehgo"):
        raise RuntimeError("the qarm_ehgo pytest plugin is not loaded: install the package (scripts/setup_env)")
