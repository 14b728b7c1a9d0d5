"""Bring your own controller: the worked example in docs/examples/pd_gravity, through every path.

Its own pytest (with nothing but the installed package and pytest), run_experiment
--controller-exe, the batch protocol (run_batch, scripts/robustness --controller-class):
the same controller, the same numbers.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from ehgo_control.control.batch import run_batch
from ehgo_control.control.controllers import load_factory
from ehgo_control.experiment.run.runner import own_name
from ehgo_control.experiment.studies import monte_carlo as mc
from ehgo_control.recording.bag_reader import load_run
from qarm_sim.twin import QArmTwin

EXAMPLE = REPO / "docs" / "examples" / "pd_gravity"


def test_the_example_s_own_tests_pass_with_only_the_installed_package(tmp_path):
    copy = tmp_path / "my_project"
    shutil.copytree(EXAMPLE, copy)
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(copy)], cwd=copy,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "3 passed" in res.stdout


def test_run_experiment_runs_it_and_batch_mode_gives_the_same_run_bit_for_bit(tmp_path):
    out = tmp_path / "run"
    cmd = f"{sys.executable} {EXAMPLE / 'pd_gravity.py'}"
    res = subprocess.run([str(REPO / "scripts" / "run_experiment"), "--scenario", "nominal", "--duration", "1.5",
                          "--controller-exe", cmd, "--out", str(out), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "Paper's claims vs this run (nominal, gains own" in res.stdout and "tool error max" in res.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "pd_gravity" and metrics["gains"] == "own"
    run = load_run(out)
    batch = run_batch(QArmTwin(), load_factory(f"{EXAMPLE / 'pd_gravity.py'}:PdGravity")(), mc.reference_for(1.5),
                      1.5)
    n = len(batch.u)
    np.testing.assert_array_equal(run.u[:n], batch.u)
    np.testing.assert_array_equal(run.q[:n], batch.q)
    assert (out / "logs" / "pd_gravity.log").is_file()


def test_a_controller_that_never_answers_is_named_in_the_error(tmp_path):
    # 20 s for the graph: the sim and the recorder must be up by then on a slow, busy machine (failed once
    # at 8 s beside a Dask tuning test), so that the controller is what is missing.
    idle = tmp_path / "idle.py"
    idle.write_text("import time\nwhile True:\n    time.sleep(1)\n")
    res = subprocess.run([str(REPO / "scripts" / "run_experiment"), "--duration", "1", "--graph-timeout", "20",
                          "--controller-exe",
                          f"{sys.executable} {idle}", "--out", str(tmp_path / "run"), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 1
    assert "your controller on joint_states" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_the_batch_protocol_runs_it_in_the_monte_carlo(tmp_path):
    from ehgo_control.experiment.studies import robustness

    rc = robustness.main(["--twins", "3", "--duration", "1.0", "--controllers", "pid/tuned", "--controller-class",
                          f"{EXAMPLE / 'pd_gravity.py'}:PdGravity", "--controller-name", "pd_gravity",
                          "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    data = json.loads((tmp_path / "robustness.json").read_text())
    assert set(data["summary"]) == {"pid/tuned", "own/pd_gravity"}
    assert data["summary"]["own/pd_gravity"]["u_tv_per_s"]["p50"] > 0


@pytest.mark.parametrize(("spec", "reason"), [("nothing", "expected module:Name"),
                                               ("no_such_module:X", "No module named"),
                                               ("ehgo_control.control.controller:Missing", "no callable 'Missing'")])
def test_a_bad_factory_is_refused_in_one_line(spec, reason):
    with pytest.raises(ValueError, match=reason):
        load_factory(spec)


def test_names_of_controller_commands():
    assert own_name("ros2 run my_pkg my_controller --ros-args -p a:=1") == "my_controller"
    assert own_name("python3 /x/y/pd_gravity.py") == "pd_gravity"
    assert own_name("/opt/bin/ctl") == "ctl"


def test_the_tuner_tunes_it_through_the_batch_protocol(tmp_path):
    from ehgo_control.experiment.studies import tune

    train = tmp_path / "train.yaml"
    train.write_text("scenarios: [nominal, disturbance]\nduration_s: 1.0\ntransient_s: 0.5\n")
    out = tmp_path / "pd_best.yaml"
    rc = tune.main(["--controller-class", f"{EXAMPLE / 'pd_gravity.py'}:PdGravity", "--space",
                    str(EXAMPLE / "space.yaml"), "--trials", "3", "--train", str(train), "--no-progress",
                    "--storage", f"sqlite:///{tmp_path / 'own.db'}", "--out", str(out)])
    assert rc == 0
    import yaml

    best = yaml.safe_load(out.read_text())
    assert set(best["params"]) == {"omega", "filter_rad_s"} and 5.0 <= best["params"]["omega"] <= 60.0
    assert best["worst_error_mm"] > 0
    # The written keywords rebuild the controller a batch run uses.
    ctl = load_factory(best["factory"])(**best["params"])
    assert ctl.kp == pytest.approx(best["params"]["omega"] ** 2)
    assert tune.main(["--controller-class", f"{EXAMPLE / 'pd_gravity.py'}:PdGravity", "--trials", "1"]) == 2
