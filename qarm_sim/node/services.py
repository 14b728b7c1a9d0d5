"""The arm's services (std_srvs): `reset` (Trigger: to `reset_pose`, time 0), `pause` (SetBool), `step`
(Trigger: `step_count` periods while paused), the twin's only: a real arm refuses them, saying why;
`estop` (Trigger: every PWM 0 at once, commands refused until re-armed) and `rearm` (Trigger)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from std_srvs.srv import SetBool, Trigger

from qarm_sim.loop import ArmLoop

NOT_PAUSABLE = "a real arm's time cannot stop: {} is for the twin (qarm_sim)"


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
        node.create_service(Trigger, "estop", self.estop)
        node.create_service(Trigger, "rearm", self.rearm)

    def _refused(self, res: Any, why: str, service: str) -> Any:
        res.success, res.message = False, why
        self.logger.warning(f"{service} service refused: {why}")
        return res

    def reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if not self.loop.backend.pausable:
            return self._refused(res, NOT_PAUSABLE.format("reset"), "reset")
        pose = np.asarray(self.loop.settings.reset_pose, dtype=float)
        self.loop.reset(pose)
        res.success, res.message = True, f"reset to {pose.tolist()} at t = 0"
        self.logger.info(f"reset service: {res.message}")
        self.publish()
        return res

    def pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        loop = self.loop
        if not loop.backend.pausable:
            if not req.data:  # running is what a real arm does: un-pausing it is a no-op that succeeds
                res.success, res.message = True, "running (a real arm is never paused)"
                return res
            return self._refused(res, NOT_PAUSABLE.format("pause"), "pause")
        loop.paused = bool(req.data)
        res.success, res.message = True, "paused" if loop.paused else "running"
        self.logger.info(f"pause service: {res.message} at t = {loop.time:.3f} s")
        if not loop.paused:
            self.resumed()
        return res

    def step(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        loop = self.loop
        if not loop.backend.pausable:
            return self._refused(res, NOT_PAUSABLE.format("step"), "step")
        if not loop.paused:
            return self._refused(res, "step works only while paused", "step")
        for _ in range(int(loop.settings.step_count)):
            loop.step()
        self.publish()
        res.success, res.message = True, f"t = {loop.time:.3f} s"
        self.logger.info(f"step service: {loop.settings.step_count} period(s), now {res.message}")
        return res

    def estop(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.loop.estop("estop service")
        res.success, res.message = True, "stopped: every PWM 0; commands refused until the rearm service"
        return res

    def rearm(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        was = self.loop.rearm()
        res.success, res.message = True, f"re-armed (cleared: {was}); the torque comes on with the next valid command"
        return res
