"""Starting a node the ROS way: --help, parameter files checked first, one-line user errors, a
clean shutdown on SIGINT or SIGTERM; and finding this package's executables as `ros2 run` does."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from qarm_ros.errors import UserError
from qarm_ros.files import PACKAGE, check_params_files
from qarm_ros.transport import nonblocking_sends

DEFAULT_NAMESPACE = "qarm"


def exit_process(code: int) -> NoReturn:
    """End a node's process (its module's __main__) once run_node has closed its nodes and shut rclpy down, or
    run_experiment's once its run is analysed: Python's and C's standard streams flushed, then os._exit. The
    interpreter's own teardown would take 0.1-0.2 s more per process (measured here; most of it the DDS
    participant's), on every stop; nothing of the process's is left to it (a node's participant leaves the
    graph as the node closes, the recorder finishes its bag in close, the runner closes its figure pool)."""
    import contextlib
    import ctypes

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more to say there
            stream.flush()
    ctypes.CDLL(None).fflush(None)
    os._exit(code)


def check_unknown_parameters(node: Any) -> None:
    """Refuse overrides (from -p or a params file) for parameters the node does not declare."""
    overrides = getattr(node, "_parameter_overrides", {})
    declared = set(node._parameters)
    unknown = sorted(n for n in overrides if n not in declared and n != "use_sim_time")
    if unknown:
        raise UserError(f"{node.get_name()}: unknown parameter(s) {unknown}; see --help for the list")


def usage(exe: str, summary: str, params: dict[str, tuple[Any, str]]) -> str:
    lines = [
        f"usage: ros2 run {PACKAGE} {exe} [--ros-args [-p NAME:=VALUE] [--params-file FILE] [-r __ns:=/NS]]",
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

    from qarm_ros.executors import make_executor, spin  # rclpy: not for a runner that only finds executables

    # SIGINT/SIGTERM end the spin loop; the nodes then close while the context is still up.
    # (rclpy's own handler shuts the context down at once, under a running callback.) A repeat
    # is ignored: a Ctrl-C reaches the recorder twice (terminal and sim) while it finishes its bag.
    stop: list[int] = []

    def request_stop(signum: int, _frame: Any) -> None:
        stop.append(signum)

    nodes: list[Any] = []
    try:
        try:
            check_params_files(argv)
        except ValueError as exc:
            raise UserError(str(exc)) from None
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


def close_nodes(nodes: Sequence[Any]) -> None:
    """Last made, first gone: each node's own close() (if it has one), then destroy_node()."""
    for node in reversed(nodes):
        close = getattr(node, "close", None)
        if close is not None:
            close()
        node.destroy_node()
