"""The raw topic mirror: every topic of a namespace taken as serialized CDR bytes.

The recorder (to its bag) and foxglove_live (to a WebSocket) both mirror the namespace: the
topics of the wire interface at once, then any other that appears under the namespace or
among the interface's absolute topics (/clock, /rosout, ...), each with the QoS it needs
(transient local for a latched one, best effort if every publisher is).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Container, Iterator
from typing import Any, cast

from rclpy.node import Node

from qarm_ros import interface
from qarm_ros.qos import is_transient_local, node_loop_qos, profile, reader_qos, subscription_qos, topic_qos

Sink = Callable[..., None]  # (bytes) or (bytes, message info)
# open(topic, type name, latched, offered QoS or None) -> what takes its messages, or None to leave it out
Opener = Callable[[str, str, bool, "list[Any] | None"], "Sink | None"]


def msg_class(type_name: str) -> Any:
    """The Python class of a message type named like "sensor_msgs/msg/JointState"."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def relative_name(node: Node, topic: str) -> str:
    ns = node.get_namespace().rstrip("/") + "/"
    return topic[len(ns):] if topic.startswith(ns) else topic


def global_topics() -> tuple[str, ...]:
    return tuple(t.name for t in interface.TOPICS if t.name.startswith("/"))


def new_topics(node: Node, seen: Container[str], skip: Container[str]) -> Iterator[tuple[str, str, list[Any]]]:
    """Topics of the node's namespace (and the interface's absolute ones) not in `seen`: (name, type, offered QoS)."""
    ns = node.get_namespace().rstrip("/") + "/"
    glob = global_topics()
    for topic, types in node.get_topic_names_and_types():
        rel = topic[len(ns):] if topic.startswith(ns) else None
        if topic in seen or rel in skip or not types:
            continue
        if rel is None and topic not in glob:
            continue
        yield topic, types[0], [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]


def offered_default(relative: str, loop_qos: str = "reliable") -> Any:
    """The QoS the interface's publisher of `relative` offers (what a bag records before it is seen)."""
    try:
        return topic_qos(relative, loop_qos)
    except KeyError:
        return profile("loop")


class RawMirror:
    """Raw subscriptions to a namespace's topics; `open` decides, per topic, where its bytes go."""

    def __init__(self, node: Node, open_topic: Opener, skip: Container[str] | None = None) -> None:
        self.node = node
        self.open_topic = open_topic
        self.skip = interface.skipped() if skip is None else skip
        self.subs: dict[str, Any] = {}
        self.loop_qos = node_loop_qos(node)  # the loop's streams taken best effort under sensor_data
        for t in interface.recorded():
            self.add(node.resolve_topic_name(t.name), t.type, None)

    def add(self, topic: str, type_name: str, offered: list[Any] | None) -> None:
        if topic in self.subs:
            return
        rel = relative_name(self.node, topic)
        if rel in self.skip:
            return
        try:
            cls = msg_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.node.get_logger().warning(f"cannot take {topic}: unknown message type {type_name}")
            self.subs[topic] = None
            return
        latched = rel in interface.latched() or is_transient_local(offered)
        sink = self.open_topic(topic, type_name, latched, offered)
        if sink is None:
            self.subs[topic] = None
            return
        qos = subscription_qos(latched, offered, best_effort=self.loop_qos == "sensor_data" and _streamed(rel))
        self.subs[topic] = self.node.create_subscription(cls, topic, cast(Any, sink), qos, raw=True)

    def discover(self) -> None:
        """Take every topic that appeared since the last call."""
        for topic, type_name, offered in new_topics(self.node, self.subs, self.skip):
            self.add(topic, type_name, offered)

    def matched(self) -> dict[str, int]:
        """Publishers matched per mirrored topic, from this side."""
        return {t: s.get_publisher_count() for t, s in self.subs.items() if s is not None}


def _streamed(relative: str) -> bool:
    try:
        return interface.topic(relative).streamed
    except KeyError:
        return False


def publisher(node: Node, name: str, qos: Any = None) -> Any:
    """A publisher of the interface's topic `name`, with the profile the table gives it (the loop's
    streams as the node's loop_qos parameter says, qarm_ros.qos.topic_qos)."""
    t = interface.topic(name)
    return node.create_publisher(msg_class(t.type), t.name, qos if qos is not None else
                                 topic_qos(name, node_loop_qos(node)))


def subscription(node: Node, name: str, callback: Callable[..., None], qos: Any = None,
                 latest: bool = False) -> Any:
    """A reader of the interface's topic `name`: latched topics transient local, the rest as the loop's
    (its streams as the node's loop_qos parameter says); `latest` for a reader that answers each
    sample, which keeps only the newest (qarm_ros.qos.reader_qos)."""
    t = interface.topic(name)
    return node.create_subscription(msg_class(t.type), t.name, callback, qos if qos is not None else
                                    reader_qos(name, node_loop_qos(node), latest))


def recorder_unmatched(node: Node, status: dict[str, str], skip: Container[str] | None = None) -> list[str]:
    """The topics of `node`'s namespace (and the interface's absolute ones) that have a publisher but
    that the recorder, by its `status` (recorder_status values), has not matched yet."""
    skip = interface.skipped() if skip is None else skip
    out = []
    for topic, _type, offered in new_topics(node, (), skip):
        if offered and int(status.get(f"{interface.MATCHED_KEY}{topic}", "0")) < 1:
            out.append(topic)
    return out
