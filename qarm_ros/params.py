"""Node parameters: declared with descriptors, and sim time by default."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter


def declare_all(node: Any, params: dict[str, tuple[Any, str]], read_only: Any = ()) -> dict[str, Any]:
    """Declare every parameter with a descriptor carrying its description; return their values.

    Names in `read_only` take effect at start-up only: their descriptors say so, and
    `ros2 param set` on them is refused with the parameter's name.
    """
    fixed = set(read_only)
    for name, (default, desc) in params.items():
        node.declare_parameter(name, default, ParameterDescriptor(description=desc, read_only=name in fixed))
    return {name: node.get_parameter(name).value for name in params}


def set_sim_time_default(node: Any) -> None:
    """use_sim_time defaults to true for every node but the arm's (a -p or file still wins)."""
    if "use_sim_time" not in getattr(node, "_parameter_overrides", {}):
        node.set_parameters([Parameter("use_sim_time", value=True)])
