"""The plan of the house: one-way dependencies between the package's rooms, no import circles (type-only
ones included), the ROS-free cores free of ROS, imports at the top, files of a readable size."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

from conftest import REPO

PACKAGES = ("qarm_ros", "qarm_sim", "ehgo_control")
# Lower layers first; a module may import only from its own layer or a lower one. A module's layer is
# that of the longest prefix it matches (ehgo_control.scenarios: "ehgo_control", the root modules).
LAYERS = ("qarm_ros", "qarm_sim", "qarm_sim.node", "ehgo_control.control", "ehgo_control", "ehgo_control.nodes",
          "ehgo_control.recording", "ehgo_control.viewing", "ehgo_control.analysis", "ehgo_control.experiment",
          "ehgo_control.testing")
ROS = ("rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "sensor_msgs", "trajectory_msgs",
       "diagnostic_msgs", "rosgraph_msgs", "std_srvs", "visualization_msgs", "geometry_msgs")
# The ROS-free cores: no rclpy and no message package, not even through what they import.
PURE = ("ehgo_control.control", "qarm_sim.twin", "qarm_sim.loop", "qarm_sim.settings", "qarm_sim.kinematics",
        "qarm_sim.hil", "qarm_sim.validation", "qarm_sim.node.clock", "qarm_ros.interface", "qarm_ros.files",
        "qarm_ros.provenance", "ehgo_control.analysis.metrics", "ehgo_control.scenarios")
MAX_LINES = 350


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (REPO / pkg).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] in ("__init__", "__main__") else parts)
            out[name if parts[-1] != "__main__" else f"{name}.__main__"] = path
    return out


def imported(path: Path, tree: ast.Module | None = None) -> list[tuple[str, ast.stmt]]:
    """Every module name `path` imports, with its statement: function-level and type-only ones too."""
    found: list[tuple[str, ast.stmt]] = []
    for node in ast.walk(tree or ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, node) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found += [(node.module, node)] + [(f"{node.module}.{a.name}", node) for a in node.names]
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    edges = {name: {m for m, _n in imported(path) if m in mods} - {name} for name, path in mods.items()}
    # A package's __init__ is not an edge back to its modules.
    return {n: {d for d in deps if not n.startswith(d + ".")} for n, deps in edges.items()}


def layer(module: str) -> int:
    return max((len(p), i) for i, p in enumerate(LAYERS) if module == p or module.startswith(p + "."))[1]


def test_no_module_imports_a_higher_layer():
    wrong = [f"{name} imports {dep}" for name, deps in graph().items() for dep in deps if layer(dep) > layer(name)]
    assert not wrong, wrong


def test_no_import_circles_not_even_type_only_ones():
    edges = graph()
    state: dict[str, int] = {}

    def visit(n: str, trail: list[str]) -> None:
        state[n] = 1
        for d in sorted(edges[n]):
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join([*trail[trail.index(d):], d]))
            if d not in state:
                visit(d, [*trail, d])
        state[n] = 2

    for n in sorted(edges):
        if n not in state:
            visit(n, [n])


def test_the_shared_plumbing_and_the_arm_know_nothing_of_the_packages_above_them():
    for name, deps in graph().items():
        if name.startswith("qarm_ros"):
            assert all(d.startswith("qarm_ros") for d in deps), (name, deps)
        if name.startswith("qarm_sim"):
            assert not any(d.startswith("ehgo_control") for d in deps), (name, deps)
    above = re.compile(r"ehgo_control(?!ler)")  # the controller's node name, ehgo_controller, is the interface's
    for path in (REPO / "qarm_sim").rglob("*.py"):  # not even as a module string (python -m ...)
        assert not above.search(path.read_text()), path
    for path in (REPO / "qarm_ros").rglob("*.py"):  # the arm's node is named qarm_sim; its modules go unnamed
        assert not above.search(path.read_text()) and not re.search(r"qarm_sim\.[a-z]", path.read_text()), path


def test_the_control_core_and_the_other_pure_cores_import_no_rclpy_even_indirectly():
    mods, edges = modules(), graph()
    direct = {n: sorted({m for m, _s in imported(p) if m.split(".")[0] in ROS}) for n, p in mods.items()}

    def closure(n: str, seen: set[str]) -> set[str]:
        for d in edges[n] - seen:
            seen.add(d)
            closure(d, seen)
        return seen

    for name in mods:
        if any(name == p or name.startswith(p + ".") for p in PURE):
            reached = {name} | closure(name, set())
            ros = {m: direct[m] for m in reached if direct[m]}
            assert not ros, f"{name} reaches ROS through {ros}"


def test_package_imports_sit_at_the_top_unless_a_comment_says_why_they_wait():
    """A function-level import of the package is for a heavy optional dependency loaded on purpose; its line says so."""
    late = []
    for name, path in modules().items():
        lines = path.read_text().splitlines()
        tree = ast.parse(path.read_text())
        top = {id(n) for n in tree.body}
        guarded = {id(n) for node in tree.body if isinstance(node, ast.If) for n in ast.walk(node)}
        for mod, stmt in imported(path, tree):
            if (mod.split(".")[0] in PACKAGES and id(stmt) not in top and id(stmt) not in guarded
                    and "#" not in lines[stmt.lineno - 1]):
                late.append(f"{name}:{stmt.lineno} imports {mod}")
    assert not late, late


def test_every_file_of_the_packages_reads_in_one_sitting():
    sizes = {str(p.relative_to(REPO)): len(p.read_text().splitlines()) for p in modules().values()}
    long = {p: n for p, n in sizes.items() if n > MAX_LINES}
    assert not long, long


def test_the_analysis_loads_no_physics_engine_and_no_linear_algebra_it_does_not_use():
    """analyze_run waits for its imports: MuJoCo (the video renders in a process of its own, the oracle is
    control.computed_torque) and scipy.linalg (the observers' discretisation) stay out of it, and so do numpy
    and the readers until its figure workers have started (the command's module imports neither)."""
    code = ("import sys, ehgo_control.analysis.analyze; print(sorted(m for m in ('mujoco', 'scipy.linalg', "
            "'matplotlib', 'rclpy', 'numpy', 'mcap', 'ehgo_control.recording.mcap_files') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_controller_node_starts_without_the_physics_engine_and_the_riccati_solver():
    """Start-up (issue 28): MuJoCo (0.2 s of import) is for the computed-torque oracle and scipy.linalg (0.4 s)
    for mode kalman's gains; a controller node of the other modes imports neither."""
    code = ("import sys, ehgo_control.nodes.controller_node; "
            "print(sorted(m for m in ('mujoco', 'scipy.linalg', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]", out.stdout
