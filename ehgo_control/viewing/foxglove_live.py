"""ROS 2 node `foxglove_live`: the run's topics, live, on a Foxglove WebSocket server.

foxglove_bridge is not on PyPI; this node does its job for one namespace with foxglove-sdk:
it subscribes raw to every topic the recorder would record (the known ones at once, any
other that appears under the namespace, /clock and /rosout), advertises each as a channel
with its ROS 2 message definition (schema encoding ros2msg) and forwards the CDR bytes as
received. Foxglove connects to ws://HOST:PORT ("Open connection", "Foxglove WebSocket").
Latched topics (robot_description) are sent again every `latched_every_s` so that a client
that connects later still gets them.
"""

from __future__ import annotations

from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from ehgo_control.recording.ros2_schema import message_definition
from qarm_ros import interface
from qarm_ros.errors import UserError
from qarm_ros.launch import DEFAULT_NAMESPACE, exit_process, run_node
from qarm_ros.params import declare_all
from qarm_ros.realtime import lower_priority
from qarm_ros.topics import RawMirror

PARAMS: dict[str, tuple[Any, str]] = {
    "host": ("127.0.0.1", "address the WebSocket server binds to (0.0.0.0: every interface)"),
    "port": (8765, "WebSocket port (0: any free port, said in the log)"),
    "exclude": ([""], "topics (relative or absolute) not served"),
    "latched_every_s": (2.0, "wall seconds between re-sends of latched topics (robot_description)"),
    "loop_qos": interface.LOOP_QOS_PARAM,
    "nice": (10, "niceness added to this process (0-19): on a busy host the viewer lags and drops, the loop "
                 "does not (the recorder's recorder_nice likewise)"),
}
SUMMARY = "Serves the namespace's topics to Foxglove over its WebSocket protocol (foxglove-sdk)."
SKIP = {*interface.skipped(), interface.PROGRESS_TOPIC}


class FoxgloveLiveNode(Node):
    raw_subscriptions = True  # CDR bytes in, the same bytes out

    def __init__(self, overrides: list[Parameter] | None = None, namespace: str = DEFAULT_NAMESPACE) -> None:
        import foxglove  # foxglove-sdk's native server: loaded by this node only

        super().__init__("foxglove_live", namespace=namespace, parameter_overrides=overrides or [])
        p = declare_all(self, PARAMS, read_only=PARAMS)
        if not 0 <= int(p["port"]) <= 65535:
            raise UserError(f"foxglove_live: port must be within 0..65535, got {p['port']}")
        problem = interface.loop_qos_problem(p["loop_qos"])
        if problem:
            raise UserError(f"foxglove_live: {problem}")
        if not float(p["latched_every_s"]) > 0:
            raise UserError(f"foxglove_live: latched_every_s must be > 0, got {p['latched_every_s']}")
        try:
            lower_priority(int(p["nice"]))
        except UserError as exc:
            raise UserError(f"foxglove_live: {exc}") from None
        self.foxglove = foxglove
        self.excluded = {self.resolve_topic_name(t) for t in p["exclude"] if t}
        self.fox = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f"qarm_ehgo {self.get_namespace()}", host=p["host"],
                                                port=int(p["port"]), context=self.fox)
        except Exception as exc:  # the port is taken, or the host is not ours
            raise UserError(f"foxglove_live: cannot serve on {p['host']}:{p['port']}: {exc}") from None
        self.port = int(self.server.port)
        self.channels: dict[str, Any] = {}
        self.latched: dict[str, bytes] = {}
        self.mirror = RawMirror(self, self._open, SKIP)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.5, self.mirror.discover, clock=steady)
        self.create_timer(float(p["latched_every_s"]), self._resend_latched, clock=steady)
        self.get_logger().info(f"Foxglove: open ws://{p['host']}:{self.port} (namespace {self.get_namespace()})")

    @property
    def subs(self) -> dict[str, Any]:
        return self.mirror.subs

    def _open(self, topic: str, type_name: str, latched: bool, _offered: list[Any] | None) -> Any:
        """A WebSocket channel for `topic` (with its ros2msg schema), and what forwards its bytes."""
        if topic in self.excluded or topic == "/parameter_events":
            return None
        try:
            schema = message_definition(type_name).encode()
        except (ValueError, FileNotFoundError) as exc:
            self.get_logger().warning(f"cannot serve {topic} ({type_name}): {exc}")
            return None
        fox = self.foxglove
        channel = fox.Channel(topic, message_encoding="cdr", context=self.fox,
                              schema=fox.Schema(name=type_name, encoding="ros2msg", data=schema))
        self.channels[topic] = channel

        def forward(data: bytes, topic: str = topic, channel: Any = channel, latched: bool = latched) -> None:
            channel.log(bytes(data), log_time=self.get_clock().now().nanoseconds)
            if latched:
                self.latched[topic] = bytes(data)

        return forward

    def _resend_latched(self) -> None:
        for topic, data in self.latched.items():
            self.channels[topic].log(data, log_time=self.get_clock().now().nanoseconds)

    def close(self) -> None:
        self.server.stop()


def main(argv: list[str] | None = None) -> int:
    return run_node("foxglove_live", SUMMARY, PARAMS, FoxgloveLiveNode, argv)


if __name__ == "__main__":
    exit_process(main())
