"""foxglove_live: a WebSocket client sees the run's channels with their ROS schemas, and gets the CDR bytes."""

from __future__ import annotations

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from ehgo_control.testing.harness import as_parameters, closed_loop
from ehgo_control.viewing.foxglove_client import FoxgloveClient as Client
from ehgo_control.viewing.foxglove_live import FoxgloveLiveNode
from qarm_sim.specs import ARM_JOINTS, GRIPPER_JOINT

NS = "/qarm/"
LOOP_TOPICS = {NS + t for t in ("joint_states", "ground_truth", "pwm_duty", "diagnostics", "joint_effort_cmd",
                                "observer_state", "controller_state", "sigma_true", "reference", "robot_markers",
                                "robot_description")} | {"/clock"}


def test_foxglove_live_serves_every_topic_of_a_run_as_ros2_cdr(qarm_ros):
    # nice 0: in this process the viewer's niceness would lower every test after it
    live = qarm_ros.add(FoxgloveLiveNode(as_parameters({"port": 0, "exclude": ["led_cmd"], "nice": 0})))
    client = Client(live.port)
    client.start()
    try:
        qarm_ros.spin_until(lambda: client.topics() >= LOOP_TOPICS or client.error is not None, 20,
                            "the advertised channels")
        assert client.error is None, client.error
        assert client.server_info["name"] == "qarm_ehgo /qarm"
        for c in client.channels.values():
            assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg" and "/msg/" in c["schemaName"]
        by_topic = {c["topic"]: c for c in client.channels.values()}
        assert by_topic[NS + "joint_states"]["schemaName"] == "sensor_msgs/msg/JointState"
        assert "MSG: std_msgs/Header" in by_topic[NS + "joint_states"]["schema"]
        assert NS + "led_cmd" not in by_topic  # excluded

        closed_loop(qarm_ros, "ehgo", scenario="disturbance", seconds=1.0)
        qarm_ros.spin_until(lambda: set(client.first) >= LOOP_TOPICS or client.error is not None, 30,
                            "a message on every topic of the loop")
        assert client.error is None, client.error
        js = deserialize_message(client.first[NS + "joint_states"], JointState)
        assert list(js.name) == [*ARM_JOINTS, GRIPPER_JOINT]
        markers = deserialize_message(client.first[NS + "robot_markers"], MarkerArray)
        assert {m.ns for m in markers.markers} >= {"links", "tool"}
        assert "<robot name=\"qarm\">" in deserialize_message(client.first[NS + "robot_description"], String).data

        # A topic that appears later under the namespace is served too.
        extra = qarm_ros.add(Node("extra_talker", namespace="qarm"))
        pub = extra.create_publisher(String, "extra_topic", 10)
        topic = NS + "extra_topic"
        qarm_ros.spin_until(lambda: client.error is not None or (
            topic in live.channels and live.channels[topic].has_sinks()
            and live.subs[topic].get_publisher_count() >= 1), 60,
            "extra_topic served and subscribed by the client")  # discovery, on a busy machine
        assert client.error is None, client.error
        pub.publish(String(data="hello"))
        qarm_ros.spin_until(lambda: topic in client.first, 30, "extra_topic's message at the client")
        assert deserialize_message(client.first[topic], String).data == "hello"
    finally:
        client.stop.set()
        client.join(5)
