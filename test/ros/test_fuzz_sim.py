"""Fuzzed commands (hypothesis) to a running sim: every message is applied or refused by kind, the
counts add up, the node stays up (the pure checks: unit/test_fuzz.py)."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ehgo_control.testing.harness import params
from qarm_ros.qos import reliable_qos
from qarm_sim.node.sim_node import QArmSimNode
from qarm_sim.specs import ARM_JOINTS

FLOATS = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([1e308, -1e308, 0.0, 1.0])
NAMES = st.lists(st.sampled_from([*ARM_JOINTS, "gripper", "", "base_joint "]) | st.text(max_size=12), max_size=6)
STAMPS = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


def test_the_sim_survives_fuzzed_commands_and_counts_each_one(qarm_ros):
    """Every message sent is either applied or refused by kind: the counts add up, the node stays up."""
    sim = qarm_ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="lockstep",
                                          start_paused=True)))
    sender = qarm_ros.add(Node("fuzzer", namespace="qarm"))
    pub = sender.create_publisher(JointState, "joint_effort_cmd", reliable_qos(100))
    qarm_ros.wait_matched(pub, 1)
    sent = [0]

    def handled() -> int:
        return sim.loop.counters.commands + sum(sim.problems.counts.values())

    @settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
    @given(names=NAMES, efforts=st.lists(FLOATS, max_size=6), stamp=STAMPS)
    def send(names, efforts, stamp):
        msg = JointState(name=list(names), effort=[float(e) for e in efforts])
        sec, nanosec = stamp
        try:
            msg.header.stamp = Time(sec=sec, nanosec=min(nanosec, 999_999_999))
        except (AssertionError, ValueError):
            return
        pub.publish(msg)
        sent[0] += 1
        qarm_ros.spin_until(lambda: handled() == sent[0], 10.0, "the sim to handle the message")

    send()
    assert sent[0] > 50
    assert handled() == sent[0]
    assert sim.twin.time_ns == 0 and sim.loop.paused  # never stepped by a refused or stale command
