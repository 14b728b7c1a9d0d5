"""The sim's services (std_srvs): `reset` (Trigger: to `reset_pose`, time 0), `pause` (SetBool),
`step` (Trigger: `step_count` periods while paused)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
from std_srvs.srv import SetBool, Trigger

if TYPE_CHECKING:
    from qarm_sim.sim_node import QArmSimNode


class SimServices:
    def __init__(self, node: QArmSimNode) -> None:
        self.node = node
        node.create_service(Trigger, "reset", self.reset)
        node.create_service(SetBool, "pause", self.pause)
        node.create_service(Trigger, "step", self.step)

    def reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        node = self.node
        pose = np.asarray(node.p["reset_pose"], dtype=float)
        node.twin.reset(pose)
        node.commands.reset()
        res.success, res.message = True, f"reset to {pose.tolist()} at t = 0"
        node.get_logger().info(f"reset service: {res.message}")
        node.publish_state()
        return res

    def pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        node = self.node
        node.paused = bool(req.data)
        res.success, res.message = True, "paused" if node.paused else "running"
        node.get_logger().info(f"pause service: {res.message} at t = {node.twin.time:.3f} s")
        if not node.paused and node.sim_clock.lockstep:
            node.sim_clock.waiting_since = time.monotonic()  # the wait for a command starts now, not when paused
            node.publish_state()
        return res

    def step(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        node = self.node
        if not node.paused:
            res.success, res.message = False, "step works only while paused"
            node.get_logger().warning(f"step service refused: {res.message}")
            return res
        for _ in range(int(node.p["step_count"])):
            node.step_physics()
        node.publish_state()
        res.success, res.message = True, f"t = {node.twin.time:.3f} s"
        node.get_logger().info(f"step service: {node.p['step_count']} period(s), now {res.message}")
        return res
