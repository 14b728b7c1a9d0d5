"""The sim's drawing of itself: `robot_markers` and `robot_description`.

robot_markers (visualization_msgs/MarkerArray, frame `world`, `markers_rate_hz` of sim time):
  ns links      the MJCF's visual geoms at the true joint angles (qarm_sim.scene)
  ns tool       the true tool point
  ns reference  the tool point of the last `markers_trail_s` of the joint reference (FK of
                the first point of the last `reference` window), i.e. the circle as it is traced
  ns trace      the true tool point over the same time
The two paths take a point every TRAIL_EVERY markers (15 Hz): 5 mm apart on the paper's circle.
robot_description (std_msgs/String, transient local): qarm_sim/models/qarm.urdf, for
robot_state_publisher and RViz on a full ROS install.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from qarm_ros.stamps import set_stamp
from qarm_ros.topics import subscription
from qarm_sim.kinematics import forward
from qarm_sim.models import urdf_text
from qarm_sim.scene import REFERENCE_RGBA, TRACE_RGBA, ArmScene
from qarm_sim.specs import ARM_JOINTS

FRAME = "world"
KIND = {"cube": Marker.CUBE, "sphere": Marker.SPHERE, "cylinder": Marker.CYLINDER}
TOOL_RGBA = (0.9, 0.1, 0.1, 1.0)
LINE_WIDTH = 0.004
TRAIL_EVERY = 2


def _marker(ns: str, mid: int, kind: int, rgba: tuple[float, float, float, float]) -> Marker:
    m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
    m.header.frame_id = FRAME
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    m.pose.orientation.w = 1.0
    m.frame_locked = False
    return m


class RobotVisuals:
    """Publishes the markers every `every` control periods and the URDF once.

    `publisher(name)` makes the publisher of a topic of the wire interface; `node` takes the
    reference (whose first point is drawn).
    """

    def __init__(self, node: Any, publisher: Callable[[str], Any], rate_hz: float, trail_s: float,
                 control_rate_hz: float) -> None:
        publisher("robot_description").publish(String(data=urdf_text()))
        self.drawn = 0
        self.pub = publisher("robot_markers") if rate_hz > 0 else None
        if self.pub is None:
            return
        self.every = max(1, round(control_rate_hz / rate_hz))
        length = max(2, round(trail_s * control_rate_hz / (self.every * TRAIL_EVERY)))
        self.reference: deque[Point] = deque(maxlen=length)
        self.trace: deque[Point] = deque(maxlen=length)
        self.reference_q: list[float] | None = None
        self.scene = ArmScene()
        subscription(node, "reference", self._on_reference)
        shapes = self.scene.shapes([0.0] * len(self.scene.qpos_index))
        self.links = [_marker("links", i, KIND[s.kind], s.rgba) for i, s in enumerate(shapes)]
        self.tool = _marker("tool", 0, Marker.SPHERE, TOOL_RGBA)
        self.tool.scale.x = self.tool.scale.y = self.tool.scale.z = 0.02
        self.ref_line = _marker("reference", 0, Marker.LINE_STRIP, REFERENCE_RGBA)
        self.trace_line = _marker("trace", 0, Marker.LINE_STRIP, TRACE_RGBA)
        for line in (self.ref_line, self.trace_line):
            line.scale.x = LINE_WIDTH
        self.msg = MarkerArray()

    def _on_reference(self, msg: JointTrajectory) -> None:
        names = list(msg.joint_names)
        if not msg.points or not all(j in names for j in ARM_JOINTS[:3]):
            return
        positions = msg.points[0].positions
        if len(positions) == len(names):
            self.reference_q = [float(positions[names.index(j)]) for j in ARM_JOINTS[:3]]

    def after_state(self, step: int, now_ns: int, q: Any) -> None:
        """Called once per published state; draws every `every` steps."""
        if self.pub is None or step % self.every:
            return
        shapes = self.scene.shapes(q)
        for m, s in zip(self.links, shapes, strict=True):
            m.pose.position.x, m.pose.position.y, m.pose.position.z = s.position
            o = m.pose.orientation
            o.w, o.x, o.y, o.z = s.quaternion
            m.scale.x, m.scale.y, m.scale.z = s.scale
        x, y, z = self.scene.tool_position()
        self.tool.pose.position = Point(x=x, y=y, z=z)
        if self.drawn % TRAIL_EVERY == 0:
            self.trace.append(Point(x=x, y=y, z=z))
            if self.reference_q is not None:
                rx, ry, rz = forward(self.reference_q)
                self.reference.append(Point(x=float(rx), y=float(ry), z=float(rz)))
            self.ref_line.points = list(self.reference)
            self.trace_line.points = list(self.trace)
        lines = [m for m in (self.ref_line, self.trace_line) if len(m.points) >= 2]  # RViz wants two
        self.msg.markers = [*self.links, self.tool, *lines]
        for m in self.msg.markers:
            set_stamp(m.header.stamp, now_ns)
        self.pub.publish(self.msg)
        self.drawn += 1
