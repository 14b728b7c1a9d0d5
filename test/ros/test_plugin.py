"""The pytest plugin the package installs: its fixtures around a shipped controller and a user's node."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray

from ehgo_control import scenarios
from ehgo_control.control.batch import run_batch
from ehgo_control.control.controllers import make_controller
from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.studies import monte_carlo as mc
from qarm_ros.qos import reliable_qos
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
    value = lambda name: res.sim.get_parameter(name).value
    qarm_ros.spin_until(lambda: value("disturbance_enabled")[0], 10.0, "the sim to take the disturbance")
    assert value("disturbance_amplitude")[0] == pytest.approx(0.5)
    assert value("disturbance_frequency")[0] == pytest.approx(2.0)


def test_the_sim_s_other_command_topics_and_what_its_state_reports(qarm_ros, qarm_loop):
    """led_cmd and gripper_cmd reach the sim; diagnostics, ground truth and velocities say what they claim."""
    res = qarm_loop("ehgo", scenario="nominal", seconds=1.0)
    node = qarm_ros.add(Node("commander", namespace="qarm"))
    led = node.create_publisher(Float64MultiArray, "led_cmd", reliable_qos(10))
    grip = node.create_publisher(Float64, "gripper_cmd", reliable_qos(10))
    qarm_ros.wait_matched(led, 1)
    qarm_ros.wait_matched(grip, 1)
    led.publish(Float64MultiArray(data=[0.2, 2.0, -1.0]))  # clipped into 0..1
    grip.publish(Float64(data=0.5))
    qarm_ros.spin_until(lambda: list(res.sim.loop.led) == [0.2, 1.0, 0.0], 10, "the LED colour")
    qarm_ros.spin_until(lambda: res.sim.loop.gripper_goal > 0, 10, "the gripper goal")
    # Velocities in the Dynamixel's 0.229 rev/min steps; ground truth carries q, qd, qdd and torque.
    unit = 0.229 * 2 * math.pi / 60
    for msg in list(res.samples.series["joint_states"].values())[::50]:
        steps = np.array(msg.velocity[:4]) / unit
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    truth = res.samples.series["ground_truth"][max(res.samples.series["ground_truth"])].points[0]
    assert len(truth.velocities) == len(truth.accelerations) == len(truth.effort) == 4
    np.testing.assert_allclose(truth.velocities, res.sim.twin.qd, atol=1e-12)
    assert 0 < int(res.samples.diagnostics["steps"]) <= res.sim.loop.counters.steps
    assert {"late_commands", "watchdog_trips", "published_joint_states", "led_rgb"} <= set(res.samples.diagnostics)
