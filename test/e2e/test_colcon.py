"""colcon build (colcon-ros, ament_python) of the package, and its launchers afterwards."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

# The venv's colcon (scripts/requirements.txt), found even when the venv's bin is not on PATH.
COLCON = shutil.which("colcon") or next((str(p) for p in (Path(sys.prefix) / "bin" / "colcon",) if p.is_file()), None)


@pytest.mark.skipif(COLCON is None, reason="colcon is installed by scripts/setup_env")
def test_colcon_build_installs_a_package_ros2_run_finds(tmp_path):
    ws = tmp_path / "ws"
    (ws / "src").mkdir(parents=True)
    # A clean copy of the sources, as a workspace would hold them.
    shutil.copytree(REPO, ws / "src" / "qarm_ehgo",
                    ignore=shutil.ignore_patterns(".venv", "runs", "build", "install", "log", ".git", "__pycache__"))
    env = dict(os.environ, PATH=f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}")
    res = subprocess.run([str(COLCON), "build", "--event-handlers", "console_direct-"], cwd=ws,
                         capture_output=True, text=True, timeout=300, env=env)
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
