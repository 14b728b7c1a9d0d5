"""The pytest plugin the package installs: its fixtures around a shipped controller and a user's node."""

from __future__ import annotations

import os

import numpy as np
import pytest

from ehgo_control import scenarios
from ehgo_control.controllers import make_controller
from ehgo_control.experiment import monte_carlo as mc
from ehgo_control.experiment.batch import run_batch
from ehgo_control.ros_params import controller_values
from qarm_sim.twin import QArmTwin, TwinConfig


def test_the_session_has_its_own_dds_domain_on_localhost():
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 100


def test_a_loop_around_the_ehgo_gives_the_batch_run_bit_for_bit_and_its_metrics(qarm_loop):
    res = qarm_loop("ehgo", scenario="disturbance", gains="tuned", seconds=1.0)
    twin = QArmTwin(TwinConfig.from_params(scenarios.load("disturbance").sim))
    batch = run_batch(twin, make_controller("ehgo", controller_values("tuned")), mc.reference_for(1.0), 1.0)
    n = len(batch.u)
    assert len(res.run.u) == n + 1  # and the command for the final state
    np.testing.assert_array_equal(res.run.u[:n], batch.u)
    np.testing.assert_array_equal(res.run.q[:n], batch.q)
    m = res.metrics
    assert m["scenario"] == "disturbance" and m["controller"] == "ehgo" and m["gains"] == "tuned"
    assert m["ee_error_max_m"] < 0.01 and m["effort"]["u_tv_per_s"]["total"] > 0
    assert m["missing_samples"] == 0


def test_disturbing_the_running_sim_changes_its_parameters(qarm_ros, qarm_loop, qarm_disturb):
    res = qarm_loop("pid", scenario="nominal", seconds=0.2)
    qarm_disturb([0.5, 0.0, 0.0, 0.0], frequency=[2.0, 0.75, 0.75, 0.75])
    qarm_ros.spin_until(lambda: res.sim.p["disturbance_enabled"][0], 10.0, "the sim to take the disturbance")
    assert res.sim.p["disturbance_amplitude"][0] == pytest.approx(0.5)
    assert res.sim.p["disturbance_frequency"][0] == pytest.approx(2.0)
