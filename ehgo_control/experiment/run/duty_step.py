"""`scripts/duty_step`: a PWM duty step on one joint of an arm (the real one through qarm_hil, or any arm
node), and its measured response set beside the twin's response to the same duty (docs/real_arm.md).

The tool answers each joint_states with u = duty / xi_k on the chosen joint (0 on the others) for
`--seconds`, after `--before` and followed by `--after` seconds of zero, as a controller would
(the stamps of the states it answers). It keeps the measured angles and speeds and the duty the arm
reports (pwm_duty), then steps the twin (qarm_sim.twin, xi = 1) through that same duty sequence from
the same start angles, and draws both: `duty_step.png`, and the samples in `duty_step.json`.
Bring the other joints up in position mode (`joint_modes`), so that gravity does not move them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from qarm_ros.interface import ARM_JOINTS
from qarm_ros.stamps import stamp_to_ns
from qarm_ros.topics import publisher, subscription
from qarm_sim.twin import TWIN_PARAMS, QArmTwin, TwinConfig


@dataclass
class StepPlan:
    joint: int
    duty: float
    before_s: float = 0.2
    seconds: float = 1.0
    after_s: float = 1.0

    def duty_at(self, t: float) -> float:
        return self.duty if self.before_s <= t < self.before_s + self.seconds else 0.0

    @property
    def total_s(self) -> float:
        return self.before_s + self.seconds + self.after_s


@dataclass
class Response:
    t: list[float] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)
    angle: list[list[float]] = field(default_factory=list)  # every arm joint's measured angle
    speed: list[float] = field(default_factory=list)
    duty: dict[int, list[float]] = field(default_factory=dict)  # by stamp: what the arm says it applied


class DutyStep(Node):
    """Answers the arm's states with the plan's duty step, keeping what comes back."""

    def __init__(self, plan: StepPlan, namespace: str) -> None:
        super().__init__("duty_step", namespace=namespace)
        self.plan = plan
        self.info: dict[str, Any] | None = None
        self.start_ns: int | None = None
        self.got = Response()
        self.cmd = publisher(self, "joint_effort_cmd")
        subscription(self, "arm_info", self._on_info)
        subscription(self, "joint_states", self._on_state, latest=True)
        subscription(self, "pwm_duty", self._on_duty)
        self.done = False

    def _on_info(self, msg: String) -> None:
        self.info = json.loads(msg.data)

    def _on_duty(self, msg: JointState) -> None:
        self.got.duty[stamp_to_ns(msg.header.stamp)] = list(msg.effort[:len(ARM_JOINTS)])

    def _on_state(self, msg: JointState) -> None:
        if self.info is None or self.done:
            return
        stamp = stamp_to_ns(msg.header.stamp)
        self.start_ns = stamp if self.start_ns is None else self.start_ns
        t = (stamp - self.start_ns) * 1e-9
        if t >= self.plan.total_s:
            self.done = True
            return
        xi = self.info.get("xi") or [1.0] * len(ARM_JOINTS)
        u = [0.0] * len(ARM_JOINTS)
        u[self.plan.joint] = self.plan.duty_at(t) / float(xi[self.plan.joint])
        self.cmd.publish(JointState(header=msg.header, name=list(ARM_JOINTS), effort=u))
        self.got.t.append(t)
        self.got.stamps.append(stamp)
        self.got.angle.append(list(msg.position[:len(ARM_JOINTS)]))
        self.got.speed.append(float(msg.velocity[self.plan.joint]))


def twin_response(plan: StepPlan, got: Response, modes: list[str], period_s: float,
                  twin_params: dict[str, Any] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The twin's angle and speed of the joint when driven by the duty the arm applied, from its start angles;
    `twin_params`: sim parameters of the twin compared (e.g. armature_scale, viscous_scale)."""
    twin = QArmTwin(TwinConfig.from_params({
        **(twin_params or {}), "xi": [1.0] * len(ARM_JOINTS), "joint_modes": modes, "initial_pose": got.angle[0],
        "control_rate_hz": 1.0 / period_s, "physics_rate_hz": 4.0 / period_s}))
    zero = [0.0] * len(ARM_JOINTS)
    angle, speed = [twin.q[plan.joint]], [twin.qd[plan.joint]]
    for k in range(1, len(got.t)):
        duty = got.duty.get(got.stamps[k], zero)  # applied over the period ending at state k
        twin.set_u(np.where(twin.position_mask, 0.0, np.asarray(duty, dtype=float)))
        twin.set_position_goal(np.asarray(got.angle[0], dtype=float))
        # a real arm's late host skips periods (its stamps say so): the arm moved on through them
        for _ in range(max(1, round((got.stamps[k] - got.stamps[k - 1]) * 1e-9 / period_s))):
            twin.step()
        angle.append(twin.q[plan.joint])
        speed.append(twin.qd[plan.joint])
    return np.asarray(angle), np.asarray(speed)


def draw(plan: StepPlan, got: Response, twin: tuple[np.ndarray, np.ndarray], out: Path) -> Path:
    import matplotlib.pyplot as plt  # only for the figure

    t = np.asarray(got.t)
    angle = np.asarray(got.angle)[:, plan.joint]
    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax[0].plot(t, [plan.duty_at(x) for x in t], "k--", label="commanded")
    applied = [got.duty.get(s, [np.nan] * len(ARM_JOINTS))[plan.joint] for s in got.stamps]
    ax[0].plot(t, applied, "C0", label="applied (pwm_duty)")
    ax[0].set(ylabel="duty")
    ax[1].plot(t, angle, "C0", label="measured")
    ax[1].plot(t, twin[0], "C1--", label="twin")
    ax[1].set(ylabel=f"{ARM_JOINTS[plan.joint]} (rad)")
    ax[2].plot(t, got.speed, "C0", label="speed reading")
    ax[2].plot(t, twin[1], "C1--", label="twin")
    ax[2].set(xlabel="t (s)", ylabel="speed (rad/s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
    ax[0].set_title(f"duty step {plan.duty:g} on {ARM_JOINTS[plan.joint]}: the arm beside the twin")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "duty_step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(plan: StepPlan, namespace: str, out: Path, timeout_s: float = 60.0,
        twin_params: dict[str, Any] | None = None) -> dict[str, Any]:
    """Drive the step on the arm in `namespace`; write the figure and the samples; return the summary."""
    own = not rclpy.ok()
    if own:
        rclpy.init()
    node = DutyStep(plan, namespace)
    end = time.monotonic() + timeout_s + plan.total_s
    try:
        while not node.done:
            if time.monotonic() > end:
                raise TimeoutError(f"no arm answered in {namespace} within {timeout_s:g} s (arm_info, joint_states)")
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()
    info, got = node.info or {}, node.got
    period = 1.0 / float(info.get("control_rate_hz", 500.0))
    twin = twin_response(plan, got, list(info.get("modes", ["pwm"] * len(ARM_JOINTS))), period, twin_params)
    figure = draw(plan, got, twin, out)
    measured = np.asarray(got.angle)[:, plan.joint]
    summary = {"joint": ARM_JOINTS[plan.joint], "duty": plan.duty, "seconds": plan.seconds, "backend": info.get(
        "backend"), "moved_rad": float(measured[-1] - measured[0]), "twin_moved_rad": float(twin[0][-1] - twin[0][0]),
        "peak_speed": float(np.max(np.abs(got.speed))), "twin_peak_speed": float(np.max(np.abs(twin[1]))),
        "figure": str(figure)}
    (out / "duty_step.json").write_text(json.dumps({**summary, "t": got.t, "angle": measured.tolist(),
                                                    "speed": got.speed, "twin_angle": twin[0].tolist(),
                                                    "twin_speed": twin[1].tolist()}))
    return summary


def twin_param_values(items: list[str]) -> dict[str, Any]:
    """NAME=VALUE pairs (YAML values) as sim parameters, checked on a twin's config; ValueError names the bad one."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise ValueError(f"{item!r}: expected NAME=VALUE")
        try:
            out[name] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"{item!r}: the value is not YAML") from None
        if name not in TWIN_PARAMS:
            raise ValueError(f"{name!r} is not a twin parameter; known: {', '.join(sorted(TWIN_PARAMS))}")
    try:
        TwinConfig.from_params(out)
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="duty_step", description=__doc__.split("\n\n")[0])
    ap.add_argument("--namespace", default="/qarm")
    ap.add_argument("--joint", type=int, default=0, help="0 base (default), 1 shoulder, 2 elbow, 3 wrist")
    ap.add_argument("--duty", type=float, default=0.1, help="the step's duty (default 0.1; the arm bounds it by "
                    "its max_duty)")
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--before", type=float, default=0.2)
    ap.add_argument("--after", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=Path("duty_step"))
    ap.add_argument("--twin-param", action="append", default=[], metavar="NAME=VALUE",
                    help="a sim parameter of the twin compared, YAML value (e.g. armature_scale=[1,1,2,1]); repeat")
    args = ap.parse_args(argv)
    if not 0 <= args.joint < len(ARM_JOINTS) or not -1.0 <= args.duty <= 1.0:
        print("duty_step: error: --joint must be 0..3 and --duty within [-1, 1]", file=sys.stderr)
        return 2
    try:
        twin_params = twin_param_values(args.twin_param)
    except ValueError as exc:
        print(f"duty_step: error: --twin-param: {exc}", file=sys.stderr)
        return 2
    try:
        summary = run(StepPlan(args.joint, args.duty, args.before, args.seconds, args.after), args.namespace, args.out,
                      twin_params=twin_params)
    except TimeoutError as exc:
        print(f"duty_step: error: {exc}", file=sys.stderr)
        return 1
    print(f"duty_step: {summary['joint']} moved {summary['moved_rad']:+.4f} rad "
          f"(twin {summary['twin_moved_rad']:+.4f}), peak speed {summary['peak_speed']:.3f} rad/s "
          f"(twin {summary['twin_peak_speed']:.3f}); {summary['figure']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
