"""colcon build (colcon-ros, ament_python) of the package, and its launchers afterwards."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("colcon") is None, reason="colcon is installed by scripts/setup_env")
def test_colcon_build_installs_a_package_ros2_run_finds(tmp_path):
    ws = tmp_path / "ws"
    (ws / "src").mkdir(parents=True)
    # A clean copy of the sources, as a workspace would hold them.
    shutil.copytree(REPO, ws / "src" / "qarm_ehgo",
                    ignore=shutil.ignore_patterns(".venv", "runs", "build", "install", "log", ".git", "__pycache__"))
    res = subprocess.run(["colcon", "build", "--event-handlers", "console_direct-"], cwd=ws,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    prefix = ws / "install" / "qarm_ehgo"
    assert (prefix / "share/ament_index/resource_index/packages/qarm_ehgo").is_file()
    assert (prefix / "share/qarm_ehgo/package.xml").is_file()
    assert (prefix / "share/qarm_ehgo/config/ehgo_tuned.yaml").is_file()
    for exe in ("qarm_sim", "ehgo_controller", "trajectory", "recorder"):
        path = prefix / "lib" / "qarm_ehgo" / exe
        assert os.access(path, os.X_OK), path
    script = f"source {ws}/install/setup.bash && {prefix}/lib/qarm_ehgo/ehgo_controller --help " \
             f"&& python3 -c 'import qarm_sim; print(qarm_sim.__file__)'"
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "usage: ros2 run qarm_ehgo ehgo_controller" in out.stdout
    assert str(ws / "install") in out.stdout  # the colcon install is what runs
