"""The package's Fast DDS discovery profile (config/fastdds_discovery.xml, qarm_ros.transport.quick_discovery):
Fast DDS reads it without complaint, and a run's processes get it unless the user set a profile of their own."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from qarm_ros.transport import PROFILE_FILES, discovery_profile, isolated_env

PROBE = ("import rclpy\n"
         "rclpy.init()\n"
         "node = rclpy.create_node('profile_probe')\n"
         "print('up', node.get_name())\n"
         "node.destroy_node()\n"
         "rclpy.shutdown()\n")


def _probe(profile: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **dict.fromkeys(PROFILE_FILES, profile)}
    return subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60, env=env)


def test_fast_dds_reads_the_profile_without_an_error():
    res = _probe(discovery_profile())
    assert res.returncode == 0 and "up profile_probe" in res.stdout, res.stderr
    assert "error" not in (res.stdout + res.stderr).lower(), res.stdout + res.stderr  # Fast DDS logs to stdout


def test_a_broken_profile_would_be_reported(tmp_path: Path):
    """The check above can fail: Fast DDS says so when it cannot parse a profile."""
    bad = tmp_path / "bad.xml"
    bad.write_text(Path(discovery_profile()).read_text().replace("<leaseAnnouncement>", "<leaseAnouncement>"))
    res = _probe(str(bad))
    assert "error" in (res.stdout + res.stderr).lower() and "bad.xml" in res.stdout, res.stdout + res.stderr


@pytest.mark.parametrize("theirs", [None, "mine.xml"])
def test_a_run_s_environment_has_the_profile_unless_the_user_set_one(theirs: str | None):
    env = {} if theirs is None else {PROFILE_FILES[0]: theirs}
    isolated_env(env)
    if theirs is None:
        assert {env[k] for k in PROFILE_FILES} == {discovery_profile()}
    else:
        assert env[PROFILE_FILES[0]] == theirs and PROFILE_FILES[1] not in env
