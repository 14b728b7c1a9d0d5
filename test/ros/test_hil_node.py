"""The real arm's node (qarm_hil) on the twin board, in an executor: the same interface as qarm_sim but the
ground truth, the twin-only services refused with a reason, estop and rearm, and the loop closed by the
unchanged controller."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.testing.harness import params
from qarm_ros import interface
from qarm_ros.interface import SIM_STATUS
from qarm_sim.node.hil_node import QArmHILNode
from qarm_sim.node.sim_node import QArmSimNode

TWIN_ONLY = {t.name for t in interface.TOPICS if t.twin_only and t.publisher == interface.ARM}


def hil(ns: str = "/h", **extra: Any) -> QArmHILNode:
    return QArmHILNode(params("qarm_hil.yaml", "qarm_hil", board="twin", record=False, **extra), namespace=ns)


def interface_of(node: Node, name: str, ns: str) -> dict[str, set[tuple[str, tuple[str, ...]]]]:
    def rel(items: list[tuple[str, list[str]]]) -> set[tuple[str, tuple[str, ...]]]:
        return {(n[len(ns) + 1:] if n.startswith(ns + "/") else n, tuple(t)) for n, t in items}
    return {"publishers": rel(node.get_publisher_names_and_types_by_node(name, ns)),
            "subscriptions": rel(node.get_subscriber_names_and_types_by_node(name, ns)),
            "services": rel(node.get_service_names_and_types_by_node(name, ns))}


def test_qarm_hil_offers_qarm_sim_s_names_and_types_but_the_ground_truth(ros):
    ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False), namespace="/s"))
    ros.add(hil("/h"))
    probe = ros.add(Node("probe"))
    seen: dict[str, Any] = {}

    def settled() -> bool:
        seen["sim"], seen["hil"] = interface_of(probe, "qarm_sim", "/s"), interface_of(probe, "qarm_hil", "/h")
        return all(len(v) >= 5 for k in ("sim", "hil") for v in (seen[k]["publishers"], seen[k]["services"]))

    ros.spin_until(settled, 30.0, "both arms' interfaces discovered")
    ros.spin_until(lambda: settled() and seen["sim"]["publishers"] - {(n, t) for n, t in seen["sim"]["publishers"]
                                                                      if n in TWIN_ONLY} == seen["hil"]["publishers"],
                   10.0, "the same publishers")
    sim, real = seen["sim"], seen["hil"]
    assert {n for n, _t in sim["publishers"] - real["publishers"]} == TWIN_ONLY == {"ground_truth"}
    assert real["publishers"] <= sim["publishers"]
    assert sim["subscriptions"] == real["subscriptions"]
    arm_services = {(n, t) for n, t in real["services"] if "/" not in n}
    assert arm_services == {(n, (t,)) for n, t in interface.SERVICES.items()}
    assert {n for n, _t in sim["services"] if "/" not in n} == set(interface.SERVICES)


def test_pause_step_and_reset_are_refused_with_a_reason_and_estop_holds_until_rearm(ros):
    arm = ros.add(hil("/h", fault_action="limp"))
    probe = ros.add(Node("probe", namespace="/h"))
    for name, srv, req in (("pause", SetBool, SetBool.Request(data=True)), ("step", Trigger, Trigger.Request()),
                           ("reset", Trigger, Trigger.Request())):
        res = ros.call(probe, srv, name, req)
        assert not res.success and "real arm" in res.message, (name, res.message)
    assert ros.call(probe, SetBool, "pause", SetBool.Request(data=False)).success  # running is what it does
    duty: list[list[float]] = []
    probe.create_subscription(JointState, "pwm_duty", lambda m: duty.append(list(m.effort)), 50)
    diag: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == SIM_STATUS:
                diag.update({kv.key: kv.value for kv in st.values}, message=st.message)

    probe.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
    cmd = probe.create_publisher(JointState, "joint_effort_cmd", 50)
    names = list(interface.ARM_JOINTS)

    def answer(msg: JointState) -> None:
        cmd.publish(JointState(header=msg.header, name=names, effort=[2.0, 0.0, 0.0, 0.0]))

    probe.create_subscription(JointState, "joint_states", answer, 50)
    ros.spin_until(lambda: len(duty) > 50 and abs(duty[-1][0] - 2.0 * 0.085) < 1e-9, 30.0, "duty xi u on the base")
    assert ros.call(probe, Trigger, "estop", Trigger.Request()).success
    assert arm.backend._written is not None and not arm.backend._written.any()  # zero at once, before a period
    n = len(duty)
    ros.spin_until(lambda: len(duty) > n + 100, 30.0, "duty after the estop")
    assert all(d == [0.0] * 4 for d in duty[n + 2:])
    ros.spin_until(lambda: int(diag.get("rejected_while_stopped", 0)) > 10 and "stopped" in diag["message"], 10.0,
                   "commands refused and counted while stopped")
    assert int(diag["estops"]) == 1
    assert ros.call(probe, Trigger, "rearm", Trigger.Request()).success
    m = len(duty)
    ros.spin_until(lambda: len(duty) > m + 20 and abs(duty[-1][0] - 0.17) < 1e-9, 10.0, "duty again after rearm")


def test_the_unchanged_controller_holds_the_arm_on_the_twin_board(ros):
    ros.add(hil("/h"))
    ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller", wait_for_reference=False,
                                      use_sim_time=True), namespace="/h"))
    probe = ros.add(Node("probe", namespace="/h"))
    states: list[JointState] = []
    probe.create_subscription(JointState, "joint_states", states.append, 100)
    start = time.monotonic()
    ros.spin_until(lambda: len(states) > 1000, 60.0, "two seconds of the loop")
    q = np.array([s.position[:4] for s in states[-500:]])
    # Regulated at home (no reference: r = the start). One executor runs the arm, the controller and the
    # probe; on a busy host the controller skips states it cannot answer in time (it answers the newest),
    # so the bound is what holds under load (0.032 rad seen there), not on a quiet host (under 0.01).
    assert np.abs(q).max() < 0.06, np.abs(q).max(axis=0)
    assert time.monotonic() - start > 1.5  # a real arm's loop runs on the wall clock
