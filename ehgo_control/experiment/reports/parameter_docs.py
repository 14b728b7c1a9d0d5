"""docs/reference.md's parameter tables, from each node's own declarations (what --help prints).

    python -m ehgo_control.experiment.reports.parameter_docs      # rewrite the block
"""

from __future__ import annotations

from ehgo_control.analysis.runs import COLUMNS, JOINT_COLUMNS
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.nodes.controller_params import PARAMS as CONTROLLER
from ehgo_control.nodes.trajectory_node import PARAMS as TRAJECTORY
from ehgo_control.recording.recorder_node import PARAMS as RECORDER
from ehgo_control.viewing.foxglove_live import PARAMS as LIVE
from qarm_ros.provenance import docs_dir
from qarm_sim.hil.settings import PARAMS as HIL
from qarm_sim.settings import PARAMS as SIM

PARAMS_BEGIN, PARAMS_END = "<!-- params:begin -->", "<!-- params:end -->"
COLUMNS_BEGIN, COLUMNS_END = "<!-- columns:begin -->", "<!-- columns:end -->"


def parameter_tables() -> str:
    out = []
    for exe, params in (("qarm_sim", SIM), ("qarm_hil", HIL), ("ehgo_controller", CONTROLLER),
                        ("trajectory", TRAJECTORY), ("recorder", RECORDER), ("foxglove_live", LIVE)):
        out += [f"#### `{exe}`", "", "| parameter | default | meaning |", "|---|---|---|"]
        for name, (default, desc) in params.items():
            out.append(f"| `{name}` | `{default!r}` | {desc.replace('|', '/')} |")
        out.append("")
    return "\n".join(out)


def columns_table() -> str:
    """The columns of a run's frame (analysis.runs.COLUMNS)."""
    out = ["| column | meaning | from | twin only |", "|---|---|---|---|"]
    for c in COLUMNS:
        name = f"{c.name}.<joint>" if c in JOINT_COLUMNS else c.name
        out.append(f"| `{name}` | {c.meaning} | {c.source} | {'yes' if c.twin_only else ''} |")
    return "\n".join(out)


def main() -> int:
    """Regenerate docs/reference.md's parameter tables and the table of a run's columns."""
    page = docs_dir() / "reference.md"
    replace_block(page, PARAMS_BEGIN, PARAMS_END, parameter_tables())
    replace_block(page, COLUMNS_BEGIN, COLUMNS_END, columns_table())
    print(f"parameter tables updated ({page})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
