"""Real-time scheduling of the thread that spins a node (ros2_control's convention), no rclpy."""

from __future__ import annotations

import ctypes
import os
import sys

from qarm_ros.errors import UserError

REALTIME_HELP = ("realtime_priority: 0 (off) or 1..99, SCHED_FIFO for the thread that runs the loop "
                 "(not the DDS threads), with memory locked; ros2_control's convention is 50")


def set_realtime_priority(priority: int) -> None:
    """Run the calling thread as SCHED_FIFO at `priority` and lock the process's memory (0: nothing).

    ros2_control's convention for a control loop. Called from a node's constructor, i.e. by the
    thread that then spins the executor; threads started earlier (DDS) keep their policy.
    Raises UserError, naming the parameter, when the value is bad or the OS refuses.
    """
    if priority == 0:
        return
    if not 1 <= priority <= 99:
        raise UserError(f"realtime_priority must be 0 (off) or within 1..99, got {priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        raise UserError(f"realtime_priority {priority}: the OS refused SCHED_FIFO ({exc.strerror}); it needs "
                        "root, CAP_SYS_NICE or an rtprio limit (ulimit -r)") from None
    libc = ctypes.CDLL(None, use_errno=True)
    mcl_current, mcl_future = 1, 2
    if libc.mlockall(mcl_current | mcl_future) != 0:
        sys.stderr.write(f"realtime_priority: memory not locked ({os.strerror(ctypes.get_errno())})\n")


def lower_priority(nice: int) -> None:
    """Add `nice` (0..19) to every thread of this process, the DDS threads started before included,
    and so to the threads they start later: a viewer that yields to the loop when the host is busy.

    Linux keeps niceness per thread (setpriority on each task of /proc/self/task); a thread started
    between the listing and its setpriority keeps its creator's value. Raises UserError when bad.
    """
    if not 0 <= nice <= 19:
        raise UserError(f"nice must be within 0..19, got {nice}")
    if nice == 0:
        return
    for task in os.listdir("/proc/self/task"):
        tid = int(task)
        try:
            os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
        except (ProcessLookupError, PermissionError):
            continue
