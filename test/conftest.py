"""Test session set-up: isolate DDS (own domain id, localhost only) before rclpy starts."""

from __future__ import annotations

import os
import random
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

_rng = random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little"))
os.environ["ROS_DOMAIN_ID"] = str(_rng.randint(1, 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")
