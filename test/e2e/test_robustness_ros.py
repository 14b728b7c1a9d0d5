"""A worst twin of scripts/robustness, re-run through ROS by the command it prints."""

from __future__ import annotations

import json
import subprocess

import pytest
import yaml
from conftest import REPO, RUN

from ehgo_control.experiment.studies import robustness

DEFAULT = REPO / "config" / "robustness" / "default.yaml"


def test_a_worst_twin_re_runs_through_ros_with_the_batch_numbers(tmp_path):
    """The printed command, on a noiseless twin: ROS and batch give the same tool error."""
    spec = yaml.safe_load(DEFAULT.read_text())
    spec["draw"]["encoder_noise_std"] = {"value": 0.0}
    spec["draw"]["command_delay_steps"] = {"value": 0}
    spec["transient_s"] = 1.0
    (tmp_path / "quiet.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "mc"
    robustness.main(["--twins", "2", "--duration", "2.0", "--controllers", "ehgo/tuned", "--file",
                     str(tmp_path / "quiet.yaml"), "--out", str(out), "--no-progress"])
    worst = json.loads((out / "robustness.json").read_text())["summary"]["ehgo/tuned"]["worst"][0]
    run = tmp_path / "ros"
    cmd = [RUN, *worst["rerun"].split()[1:], "--out", str(run), "--no-progress"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((run / "metrics.json").read_text())
    assert 1000.0 * metrics["ee_error_max_m"] == pytest.approx(worst["ee_error_max_mm"], rel=0.02)
