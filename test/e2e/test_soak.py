"""The soak benchmark's short version: every process followed, Foxglove served, the bag read back.

Memory staying flat and late commands not growing are what the 30-minute soak shows
(docs/performance.md); half a minute shows that the soak measures them, and what it writes."""

from __future__ import annotations

import json
import subprocess

from conftest import REPO


def test_a_short_soak_follows_every_process_and_reads_its_bag_back(tmp_path):
    res = subprocess.run([str(REPO / "scripts" / "benchmark"), "--soak", "0.5", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    soak = json.loads((tmp_path / "soak.json").read_text())
    assert set(soak["series"]) == {"qarm_sim", "ehgo_controller", "trajectory", "recorder", "foxglove_live"}
    assert all(len(points) >= 3 for points in soak["series"].values())
    assert all(mib > 10 for mib in soak["rss_mib_end"].values())  # each a Python process with rclpy loaded
    assert soak["bag_messages"] > 15000  # 30 s at 500 Hz, every topic (whether all of it: load decides)
    assert soak["foxglove_messages"] > 0 and (tmp_path / "soak.png").stat().st_size > 0
    assert "| recorder |" in res.stdout and "late commands in the last" in res.stdout
