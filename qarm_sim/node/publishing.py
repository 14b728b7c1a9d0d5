"""What the arm's node publishes, as the wire interface lays it out: the state of every control
period (joint_states, /clock, ground_truth, pwm_duty), diagnostics, arm_info, and the count of
every message sent (the counts a recorder must match)."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectoryPoint

from qarm_ros import interface
from qarm_ros.interface import ARM, CLOCK, GRIPPER_JOINT, JOINT_STATE, POINT, SIM_STATUS, joint_status
from qarm_ros.stamps import ns_to_stamp, set_stamp
from qarm_ros.topics import msg_class, publisher
from qarm_sim.loop import ArmLoop


class Counted:
    """A publisher that counts what it sends into `counts[name]`."""

    def __init__(self, pub: Any, name: str, counts: dict[str, int]) -> None:
        self.pub, self.name, self.counts = pub, name, counts
        self.topic_name = pub.topic_name
        counts.setdefault(name, 0)

    def publish(self, msg: Any) -> None:
        self.pub.publish(msg)
        self.counts[self.name] += 1

    def __getattr__(self, name: str) -> Any:  # the rest is the publisher's (matching, QoS)
        return getattr(self.pub, name)


class Outbox:
    """The arm's publishers of the wire interface, each counting what it sends."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.counts: dict[str, int] = {}
        self.pubs: dict[str, Counted] = {}

    def publisher(self, name: str) -> Counted:
        self.pubs[name] = Counted(publisher(self.node, name), name, self.counts)
        return self.pubs[name]


def _message(spec: interface.Topic) -> Any:
    """A message of the topic's layout, with its joint names, to be reused for every publish."""
    cls = msg_class(spec.type)
    if spec.layout == JOINT_STATE:
        return cls(name=list(spec.joints))
    if spec.layout == POINT:
        return cls(joint_names=list(spec.joints), points=[JointTrajectoryPoint()])
    return cls()


class StatePublisher:
    """Publishes `loop`'s state every period; `counters()` and `rejected()` go into diagnostics."""

    def __init__(self, outbox: Outbox, loop: ArmLoop, counters: Callable[[], Mapping[str, int]],
                 rejected: Callable[[], Mapping[str, int]], after_state: Callable[[int, int, Any], None],
                 recorder: Callable[[], str] = lambda: "off") -> None:
        self.loop = loop
        self.settings = loop.settings
        self.counts = outbox.counts
        self.counters = counters
        self.rejected = rejected
        self.after_state = after_state
        self.recorder = recorder
        arm = loop.backend
        self.step_topics = []
        for spec in interface.published_by(ARM):
            if not spec.per_step or (spec.twin_only and not arm.has_ground_truth):
                continue
            if spec.layout == CLOCK and not self.settings.publish_clock:
                continue
            self.step_topics.append((spec, outbox.publisher(spec.name), _message(spec)))
        self.pub_diag = outbox.publisher("diagnostics")
        self.hardware_id = f"qarm_{arm.kind}"
        self.diag_every = max(1, round(self.settings.control_rate_hz / max(self.settings.diagnostics_rate_hz, 1e-9)))
        info = {"backend": arm.kind, "clock_mode": self.settings.clock_mode,
                "control_rate_hz": self.settings.control_rate_hz, "ground_truth": arm.has_ground_truth,
                "modes": list(arm.modes), "xi": [float(v) for v in getattr(arm, "xi", [])]}
        outbox.publisher("arm_info").publish(String(data=json.dumps(info)))

    def publish_state(self, republish: bool = False) -> None:
        """The latest state, joint_states first (what the controller waits for); with `republish`
        only the topics that go out again with a lockstep state nobody answered."""
        loop = self.loop
        now = loop.time_ns
        signals, gripper = loop.signals(), loop.gripper_signals()
        for spec, pub, msg in self.step_topics:
            if republish and not spec.republished:
                continue
            if spec.layout == CLOCK:
                set_stamp(msg.clock, now)
            else:
                set_stamp(msg.header.stamp, now)
                extra = GRIPPER_JOINT in spec.joints
                interface.encode(spec, msg, {m: [*signals[m], gripper.get(m, 0.0)] if extra else signals[m]
                                             for m in spec.fields})
            pub.publish(msg)
        if republish:
            return
        self.after_state(loop.counters.steps, now, loop.backend.q)
        if loop.counters.steps % self.diag_every == 0:
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        loop = self.loop
        arm, tr = loop.backend, loop.last_truth
        arr = DiagnosticArray()
        arr.header.stamp = ns_to_stamp(loop.time_ns)
        for k, joint in enumerate(interface.ARM_JOINTS):
            st = DiagnosticStatus(name=joint_status(joint), hardware_id=self.hardware_id)
            duty = tr.duty[k] if tr else 0.0
            clipped = bool(tr.duty_clipped[k]) if tr else False
            st.level = DiagnosticStatus.WARN if clipped else DiagnosticStatus.OK
            st.message = "duty clipped at +-1" if clipped else ("ok" if arm.torque_enabled else "torque off")
            st.values = [
                KeyValue(key="mode", value=arm.modes[k]),
                KeyValue(key="pwm_duty", value=f"{duty:.6f}"),
                KeyValue(key="current_A", value=f"{tr.current[k] if tr else 0.0:.6f}"),
                KeyValue(key="torque_Nm", value=f"{tr.torque[k] if tr else 0.0:.6f}"),
                KeyValue(key="disturbance", value=f"{tr.disturbance[k] if tr else 0.0:.6f}"),
                KeyValue(key="duty_clipped_steps", value=str(int(loop.clip_steps[k]))),
            ]
            temperature = getattr(arm, "temperature", None)  # a real arm's servos report theirs
            if temperature is not None:
                st.values.append(KeyValue(key="temperature_C", value=f"{temperature[k]:.1f}"))
            arr.status.append(st)
        self.counts["diagnostics"] += 1  # counted before it is built: its own counts include it
        summary = DiagnosticStatus(name=SIM_STATUS, hardware_id=self.hardware_id, level=DiagnosticStatus.OK)
        summary.message = ("torque on" if arm.torque_enabled else
                           f"torque off ({'stopped: ' + loop.stopped if loop.stopped else 'watchdog'})")
        values: dict[str, Any] = {**self.counters(), **{f"published_{k}": v for k, v in self.counts.items()}}
        values.update({f"rejected_{k}": v for k, v in self.rejected().items()})
        values["sim_time"] = f"{loop.time:.6f}"
        values["led_rgb"] = ",".join(f"{v:.3f}" for v in loop.led)
        values["recorder"] = self.recorder()
        summary.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status.append(summary)
        self.pub_diag.pub.publish(arr)
