"""sigma_true: the true lumped uncertainty (eq. 3) on the twin, for display next to sigma_hat.

From ground_truth's mean acceleration of the period ending at a stamp and the u the controller
sent for that period (at the sample before): sigma = qdd - u / mu. The law never reads it; on a
real arm (no ground_truth) nothing is published.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sensor_msgs.msg import JointState

from ehgo_control.control.observer import sigma_of
from qarm_ros import interface
from qarm_ros.interface import ARM_JOINTS
from qarm_ros.stamps import set_stamp

KEEP = 8  # the last few u sent, by stamp


class SigmaTrue:
    def __init__(self, publisher: Any) -> None:
        self.pub = publisher
        self.spec = interface.topic("sigma_true")
        self.sent_u: dict[int, np.ndarray] = {}  # stamp -> u sent
        self._msg = JointState(name=list(ARM_JOINTS))

    def sent(self, stamp_ns: int, u: np.ndarray) -> None:
        self.sent_u[stamp_ns] = u.copy()
        if len(self.sent_u) > KEEP:
            del self.sent_u[min(self.sent_u)]

    def truth(self, stamp_ns: int, qdd_mean: np.ndarray, mu: np.ndarray) -> None:
        """sigma (eq. 3) over the period ending at `stamp_ns`, under the u sent at the sample before."""
        before = [s for s in self.sent_u if s < stamp_ns]
        if not before:
            return
        u = self.sent_u[max(before)]
        set_stamp(self._msg.header.stamp, stamp_ns)
        interface.encode(self.spec, self._msg, {"sigma": sigma_of(qdd_mean, u, mu).tolist()})
        self.pub.publish(self._msg)
