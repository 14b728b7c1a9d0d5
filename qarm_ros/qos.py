"""The QoS profiles of the wire interface, and the recorder's view of what a publisher offers."""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from qarm_ros import interface

LOOP_DEPTH = 100  # the sim's topics and every node's readers of them
STATUS_DEPTH = 10
# A stalled recorder's transport drops samples, which DDS later repairs from each writer's
# history. The sim stops stepping while its own samples wait (interface.BACKLOG); a node
# answering each state can still publish while its own repair waits, so its history must
# outlast that: about 1.3 s of lockstep at x1.5, where the repair took 0.04 to 0.8 s.
ANSWER_DEPTH = 1000


def reliable_qos(depth: int = LOOP_DEPTH) -> QoSProfile:
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def answer_qos() -> QoSProfile:
    """QoS for the messages a controller or trajectory publishes in answer to the sim's states."""
    return reliable_qos(ANSWER_DEPTH)


def latched_qos() -> QoSProfile:
    """Latched like robot_state_publisher's: a late subscriber still gets the last message."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


PROFILES = {"loop": reliable_qos, "answer": answer_qos, "latched": latched_qos,
            "status": lambda: reliable_qos(STATUS_DEPTH)}


def profile(name: str) -> QoSProfile:
    """A profile of the wire interface table by its name (loop, answer, latched, status)."""
    return PROFILES[name]()


def node_loop_qos(node: Any) -> str:
    """The loop QoS a node chose (its loop_qos parameter), reliable if it has none."""
    if node.has_parameter("loop_qos"):
        return str(node.get_parameter("loop_qos").value)
    return "reliable"


def topic_qos(name: str, loop_qos: str = "reliable") -> QoSProfile:
    """The publisher's profile of an interface topic under a loop QoS choice."""
    t = interface.topic(name)
    if loop_qos == "sensor_data" and t.streamed:
        return qos_profile_sensor_data
    return profile(t.qos)


def reader_qos(name: str, loop_qos: str = "reliable", latest: bool = False) -> QoSProfile:
    """A reader's profile of an interface topic: latched ones transient local, the rest as the loop's.

    latest: a reader that answers each sample (a controller's states, the arm's commands) keeps
    only the newest (depth 1). A node that falls behind then answers the newest state and skips
    the rest (counted as bridged), instead of working through a queue of LOOP_DEPTH old ones, a
    lag it never makes up at 500 Hz (measured: 0.2 s behind against 1 ms, docs/performance.md).
    """
    t = interface.topic(name)
    if loop_qos == "sensor_data" and t.streamed:
        qos = qos_profile_sensor_data
    else:
        qos = profile("latched") if t.qos == "latched" else profile("loop")
    if latest:
        qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=qos.reliability,
                         durability=qos.durability)
    return qos


def subscription_qos(latched: bool, offered: list[Any] | None, best_effort: bool = False) -> QoSProfile:
    """KEEP_ALL reliable (best effort if every publisher is, or if asked); transient local for a latched topic."""
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
    if best_effort or (offered and all(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in offered)):
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    if latched:
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def is_transient_local(offered: list[Any] | None) -> bool:
    return bool(offered and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered))


def qos_dict(qos: Any) -> dict[str, Any]:
    """A QoS profile as rosbag2 writes it into a bag's offered_qos_profiles."""
    def dur(d: Any) -> dict[str, int]:
        ns = int(d.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {
        "history": qos.history.name.lower(), "depth": int(qos.depth),
        "reliability": qos.reliability.name.lower(), "durability": qos.durability.name.lower(),
        "deadline": dur(qos.deadline), "lifespan": dur(qos.lifespan), "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": dur(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }
