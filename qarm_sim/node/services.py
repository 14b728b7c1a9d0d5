"""The arm's services (std_srvs): `reset` (Trigger: to `reset_pose`, time 0), `pause` (SetBool),
`step` (Trigger: `step_count` periods while paused)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from std_srvs.srv import SetBool, Trigger

from qarm_sim.loop import ArmLoop


class SimServices:
    """The services of `node`'s namespace, on `loop`; `publish()` sends the state, `resumed()` tells the clock
    (which, in lockstep, steps on an answer that came while paused, or sends the state again)."""

    def __init__(self, node: Any, loop: ArmLoop, publish: Callable[[], None], resumed: Callable[[], None]) -> None:
        self.loop = loop
        self.publish = publish
        self.resumed = resumed
        self.logger = node.get_logger()
        node.create_service(Trigger, "reset", self.reset)
        node.create_service(SetBool, "pause", self.pause)
        node.create_service(Trigger, "step", self.step)

    def reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        pose = np.asarray(self.loop.settings.reset_pose, dtype=float)
        self.loop.reset(pose)
        res.success, res.message = True, f"reset to {pose.tolist()} at t = 0"
        self.logger.info(f"reset service: {res.message}")
        self.publish()
        return res

    def pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        loop = self.loop
        loop.paused = bool(req.data)
        res.success, res.message = True, "paused" if loop.paused else "running"
        self.logger.info(f"pause service: {res.message} at t = {loop.time:.3f} s")
        if not loop.paused:
            self.resumed()
        return res

    def step(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        loop = self.loop
        if not loop.paused:
            res.success, res.message = False, "step works only while paused"
            self.logger.warning(f"step service refused: {res.message}")
            return res
        for _ in range(int(loop.settings.step_count)):
            loop.step()
        self.publish()
        res.success, res.message = True, f"t = {loop.time:.3f} s"
        self.logger.info(f"step service: {loop.settings.step_count} period(s), now {res.message}")
        return res
