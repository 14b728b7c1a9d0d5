"""The executors nodes run in: LeanExecutor's semantics, and one closed loop in each kind."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from ehgo_control.control.batch import run_batch
from ehgo_control.control.controllers import make_controller
from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.studies import monte_carlo as mc
from ehgo_control.testing.harness import closed_loop, ros_session
from qarm_ros.errors import UserError
from qarm_ros.executors import EXECUTORS, make_executor
from qarm_ros.lean_executor import LeanExecutor
from qarm_sim.twin import QArmTwin


@pytest.fixture
def lean():
    with ros_session(LeanExecutor) as ros:
        yield ros


def test_lean_executor_runs_subscriptions_timers_services_and_clients(lean):
    ros = lean
    node = ros.add(Node("lean_probe", namespace="qarm"))
    got: list[float] = []
    ticks = [0]
    node.create_subscription(JointState, "lean_topic", lambda m: got.append(m.position[0]), 100)
    node.create_timer(0.01, lambda: ticks.__setitem__(0, ticks[0] + 1))
    node.create_service(SetBool, "lean_srv", lambda req, resp: setattr(resp, "success", req.data) or resp)
    pub = node.create_publisher(JointState, "lean_topic", 100)
    ros.wait_matched(pub, 1)
    for k in range(50):  # a burst: drained in order, nothing lost
        pub.publish(JointState(name=["a"], position=[float(k)]))
    ros.spin_until(lambda: len(got) == 50, 10, "the burst")
    assert got == [float(k) for k in range(50)]
    ros.spin_until(lambda: ticks[0] >= 5, 10, "timer ticks")
    client = node.create_client(SetBool, "lean_srv")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(SetBool.Request(data=True))
    done: list[bool] = []
    future.add_done_callback(lambda f: done.append(f.result().success))  # runs as a task of the executor
    ros.spin_until(lambda: bool(done), 10, "the service answer")
    assert done == [True]


def test_lean_executor_runs_coroutine_callbacks_and_picks_up_new_entities(lean):
    ros = lean
    executor = ros.executor
    node = ros.add(Node("lean_coro", namespace="qarm"))
    seen: list[int] = []

    async def on_msg(m: JointState) -> None:
        seen.append(len(m.name))

    pub = node.create_publisher(JointState, "lean_coro_topic", 10)
    executor.spin_once(timeout_sec=0.01)  # the wait set is built without the subscription
    node.create_subscription(JointState, "lean_coro_topic", on_msg, 10)
    ros.wait_matched(pub, 1)
    pub.publish(JointState(name=["a", "b"]))
    ros.spin_until(lambda: seen == [2], 10, "the coroutine callback")


@pytest.mark.parametrize("kind", EXECUTORS)
def test_the_closed_loop_is_the_same_in_every_executor(kind):
    """Lockstep makes the run independent of the executor: identical commands (floats), sample by sample,
    against the batch run of the same loop (no executor at all)."""
    with ros_session(lambda: make_executor(kind)) as ros:
        stamps, u = closed_loop(ros, seconds=1.0).samples.commands()
        cmds = dict(zip(stamps.tolist(), u.tolist(), strict=True))
    batch = run_batch(QArmTwin(), make_controller("ehgo", controller_values("tuned")), mc.reference_for(1.0), 1.0)
    stamps = sorted(cmds)[:len(batch.u)]
    assert stamps == [k * 2_000_000 for k in range(len(batch.u))]
    np.testing.assert_array_equal(np.array([cmds[s][:4] for s in stamps]), batch.u[:len(stamps)])


def test_make_executor_names_a_bad_choice(monkeypatch):
    monkeypatch.setenv("QARM_EXECUTOR", "fast")
    with pytest.raises(UserError, match="QARM_EXECUTOR must be one of"):
        make_executor()
    monkeypatch.setenv("QARM_EXECUTOR", "events")
    rclpy.init()
    try:
        assert isinstance(make_executor(raw=True), LeanExecutor)  # EventsExecutor fails on raw subscriptions
    finally:
        rclpy.try_shutdown()


def test_lean_executor_still_delivers_qos_events(lean):
    """Event handlers are polled less often, not dropped: an incompatible QoS is reported."""
    ros = lean
    node = ros.add(Node("lean_events", namespace="qarm"))
    seen: list[object] = []
    node.create_subscription(JointState, "lean_qos", lambda m: None,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
                             event_callbacks=SubscriptionEventCallbacks(incompatible_qos=seen.append))
    node.create_publisher(JointState, "lean_qos", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    ros.spin_until(lambda: bool(seen), 10, "the incompatible-QoS event")
