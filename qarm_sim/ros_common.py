"""Small helpers shared by every node of the package: start-up, parameters, logging.

Nodes stay thin: they declare parameters with descriptors, validate them on set,
and hand values to the pure-Python cores.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections import Counter
from collections.abc import Callable, MutableMapping, Sequence
from pathlib import Path
from typing import Any

DEFAULT_NAMESPACE = "qarm"
PACKAGE = "qarm_ehgo"


class UserError(Exception):
    """A mistake in how a node was started (bad file, bad parameter): one line, no traceback."""


def _params_files(argv: Sequence[str]) -> list[str]:
    files, ros_args = [], False
    it = iter(argv)
    for arg in it:
        if arg == "--ros-args":
            ros_args = True
        elif arg == "--" :
            ros_args = False
        elif ros_args and arg == "--params-file":
            files.append(next(it, ""))
    return files


def check_params_files(argv: Sequence[str]) -> None:
    """Fail early, in one line, on a missing or malformed --params-file."""
    import yaml

    for name in _params_files(argv):
        path = Path(name)
        if not name or not path.is_file():
            raise UserError(f"parameters file not found: {name!r}")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            where = getattr(exc, "problem_mark", None)
            line = f" (line {where.line + 1})" if where is not None else ""
            raise UserError(f"parameters file {name} is not valid YAML{line}") from None
        if not isinstance(data, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict) for v in data.values()
        ):
            raise UserError(f"parameters file {name}: expected '<node name or /**>: ros__parameters: {{...}}'")


def check_unknown_parameters(node: Any) -> None:
    """Refuse overrides (from -p or a params file) for parameters the node does not declare."""
    overrides = getattr(node, "_parameter_overrides", {})
    declared = set(node._parameters)
    unknown = sorted(n for n in overrides if n not in declared and n != "use_sim_time")
    if unknown:
        raise UserError(f"{node.get_name()}: unknown parameter(s) {unknown}; see --help for the list")


def usage(exe: str, summary: str, params: dict[str, tuple[Any, str]]) -> str:
    lines = [
        f"usage: ros2 run qarm_ehgo {exe} [--ros-args [-p NAME:=VALUE] [--params-file FILE] [-r __ns:=/NS]]",
        "",
        summary,
        "",
        f"Default namespace: /{DEFAULT_NAMESPACE}. Parameters (default):",
    ]
    for name, (default, desc) in params.items():
        lines.append(f"  {name} ({default!r}): {desc}")
    return "\n".join(lines)


def run_node(
    exe: str, summary: str, params: dict[str, tuple[Any, str]], factory: Callable[[], Any],
    argv: Sequence[str] | None = None,
) -> int:
    """Start a node (or, when `factory` returns a list, several in one executor) the ROS way.

    --help, one-line user errors, a clean shutdown on SIGINT or SIGTERM.
    """
    argv = list(sys.argv if argv is None else argv)
    user_args = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user_args or "--help" in user_args:
        print(usage(exe, summary, params))
        return 0
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # SIGINT/SIGTERM end the spin loop; the nodes then close while the context is still up.
    # (rclpy's own handler shuts the context down at once, under a running callback.) A repeat
    # is ignored: a Ctrl-C reaches the recorder twice (terminal and sim) while it finishes its bag.
    stop: list[int] = []

    def request_stop(signum: int, _frame: Any) -> None:
        stop.append(signum)

    nodes: list[Any] = []
    try:
        check_params_files(argv)
        nonblocking_sends(os.environ)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, request_stop)
        made = factory()
        nodes = list(made) if isinstance(made, list | tuple) else [made]
        for node in nodes:
            check_unknown_parameters(node)
        executor = make_executor(raw=any(getattr(n, "raw_subscriptions", False) for n in nodes))
        for node in nodes:
            executor.add_node(node)
        spin(executor, stop=lambda: bool(stop))
    except UserError as exc:
        print(f"{exe}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # rclpy reports bad --ros-args as RCLError
        if type(exc).__name__ in ("RCLError", "ParameterException", "InvalidParameterValueException"):
            print(f"{exe}: error: {exc}".splitlines()[0], file=sys.stderr)
            return 2
        raise
    finally:
        close_nodes(nodes)
        rclpy.try_shutdown()
    return 0


def package_executable(exe: str) -> Path | None:
    """`exe` of this package resolved as `ros2 run` does (the ament index, then lib/<package>/<exe>)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
        path = Path(prefix) / "lib" / PACKAGE / exe
        if marker.is_file() and path.is_file() and os.access(path, os.X_OK):
            return path
    return None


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
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    mcl_current, mcl_future = 1, 2
    if libc.mlockall(mcl_current | mcl_future) != 0:
        sys.stderr.write(f"realtime_priority: memory not locked ({os.strerror(ctypes.get_errno())})\n")


def close_nodes(nodes: Sequence[Any]) -> None:
    """Last made, first gone: each node's own close() (if it has one), then destroy_node()."""
    for node in reversed(nodes):
        close = getattr(node, "close", None)
        if close is not None:
            close()
        node.destroy_node()


EXECUTORS = ("events", "lean", "single")


def make_executor(kind: str | None = None, raw: bool = False) -> Any:
    """The executor a node runs in: `kind`, else $QARM_EXECUTOR, else "events".

    events: rclpy's EventsExecutor (lowest latency and CPU, measured by scripts/benchmark);
    lean: qarm_sim.lean_executor.LeanExecutor; single: rclpy's SingleThreadedExecutor.
    A node with raw (serialized) subscriptions, `raw=True`, gets "lean" instead of
    "events": rclpy 7.1.6's EventsExecutor fails on them ("null argument to internal routine").
    """
    kind = kind or os.environ.get("QARM_EXECUTOR", "") or "events"
    if kind not in EXECUTORS:
        raise UserError(f"QARM_EXECUTOR must be one of {EXECUTORS}, got {kind!r}")
    if kind == "events" and raw:
        kind = "lean"
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "lean":
        from qarm_sim.lean_executor import LeanExecutor

        return LeanExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def spin(executor: Any, period: float = 0.1, stop: Callable[[], bool] = lambda: False) -> None:
    """Run callbacks until shutdown or `stop()`, waking at least every `period` s.

    A loop of spin_once rather than spin(): the EventsExecutor of rclpy 7.1.6 busy-loops
    in spin() without firing timers or seeing SIGINT, while its spin_once behaves.
    """
    import rclpy

    context = executor.context
    while rclpy.ok(context=context) and not stop():
        executor.spin_once(timeout_sec=period)


class ThrottledLog:
    """Counts problems by kind and logs each kind at most once per `period` seconds."""

    def __init__(self, logger: Any, period: float = 2.0) -> None:
        self.logger = logger
        self.period = period
        self.counts: Counter[str] = Counter()
        self._last: dict[str, float] = {}

    def __call__(self, kind: str, message: str) -> None:
        self.counts[kind] += 1
        now = time.monotonic()
        if now - self._last.get(kind, -math.inf) >= self.period:
            self._last[kind] = now
            self.logger.warning(f"{message} [{kind}: {self.counts[kind]} so far]")


def declare_all(node: Any, params: dict[str, tuple[Any, str]], read_only: Any = ()) -> None:
    """Declare every parameter with a descriptor carrying its description.

    Names in `read_only` take effect at start-up only: their descriptors say so, and
    `ros2 param set` on them is refused with the parameter's name.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    fixed = set(read_only)
    for name, (default, desc) in params.items():
        node.declare_parameter(name, default, ParameterDescriptor(description=desc, read_only=name in fixed))


def stamp_to_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp: Any, ns: int) -> None:
    """Write `ns` into a builtin_interfaces/Time in place (publishers reuse their messages)."""
    stamp.sec = ns // 1_000_000_000
    stamp.nanosec = ns % 1_000_000_000


def ns_to_stamp(ns: int) -> Any:
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# Fast DDS's own transports (shared memory and UDPv4), with UDP sends that never wait: on a full
# socket the datagram counts as lost and reliable topics repair it. With the default blocking
# send a publish waits as long as a dead link lasts (the queue of a neighbour that does not
# answer ARP holds the socket's whole send buffer), and the arm's loop with it. (Under
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps picks a loopback UDP transport of its own.)
NONBLOCKING_TRANSPORTS = ("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?non_blocking=true")
TRANSPORT_SETTINGS = ("FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def nonblocking_sends(env: MutableMapping[str, str]) -> bool:
    """Set NONBLOCKING_TRANSPORTS in `env` (before rclpy.init) unless transports are configured there; True if set."""
    if any(k in env for k in TRANSPORT_SETTINGS):
        return False
    env[NONBLOCKING_TRANSPORTS[0]] = NONBLOCKING_TRANSPORTS[1]
    return True


def reliable_qos(depth: int = 100) -> Any:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


# A stalled recorder's transport drops samples, which DDS later repairs from each writer's
# history. The sim stops stepping while its own samples wait (recorder_supervisor.BACKLOG); a
# node answering each state can still publish while its own repair waits, so its history must
# outlast that: about 1.3 s of lockstep at x1.5, where the repair took 0.04 to 0.8 s.
ANSWER_DEPTH = 1000


def answer_qos() -> Any:
    """QoS for the messages a controller or trajectory publishes in answer to the sim's states."""
    return reliable_qos(ANSWER_DEPTH)
