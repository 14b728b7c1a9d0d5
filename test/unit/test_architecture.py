"""The plan of the house: one-way dependencies between the package's rooms, no import circles."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO

# Lower layers first; a module may import only from its own layer or a lower one.
LAYERS = ("qarm_sim", "ehgo_control", "ehgo_control.recording", "ehgo_control.viewing", "ehgo_control.analysis",
          "ehgo_control.experiment", "ehgo_control.testing")


def modules() -> dict[str, Path]:
    out = {}
    for pkg in ("qarm_sim", "ehgo_control"):
        for path in (REPO / pkg).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def imports(path: Path, known: set[str]) -> set[str]:
    """Every module of the package that `path` imports at run time, function-level imports too.

    Imports under `if TYPE_CHECKING:` (annotations only) are left out.
    """
    tree = ast.parse(path.read_text())
    typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
                   and getattr(node.test, "id", "") == "TYPE_CHECKING" for n in ast.walk(node)}
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found |= {n for n in names if n in known}
    return found


def layer(module: str) -> int:
    return max(i for i, prefix in enumerate(LAYERS) if module == prefix or module.startswith(prefix + "."))


def test_no_module_imports_a_higher_layer():
    mods = modules()
    wrong = []
    for name, path in mods.items():
        for dep in imports(path, set(mods)):
            if layer(dep) > layer(name):
                wrong.append(f"{name} imports {dep}")
    assert not wrong, wrong


def test_no_import_circles():
    mods = modules()
    graph = {name: imports(path, set(mods)) - {name} for name, path in mods.items()}
    # A package's __init__ is not an edge back to its modules.
    graph = {n: {d for d in deps if not n.startswith(d + ".")} for n, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(n: str, trail: list[str]) -> None:
        state[n] = 1
        for d in sorted(graph[n]):
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join([*trail[trail.index(d):], d]))
            if d not in state:
                visit(d, [*trail, d])
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])


def test_the_arm_names_nothing_of_the_control_package():
    """Not even as a module string (python -m ...), which no import would show."""
    for path in (REPO / "qarm_sim").rglob("*.py"):
        assert "ehgo_control" not in path.read_text(), path
