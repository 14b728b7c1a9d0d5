"""Generated blocks of the docs: the text between a begin and an end marker, rewritten whole."""

from __future__ import annotations

from pathlib import Path


def replace_block(page: Path, begin: str, end: str, content: str) -> None:
    """Rewrite what stands between `begin` and `end` in `page`; refuse, naming them, if either is missing."""
    text = page.read_text()
    if begin not in text or end not in text:
        raise ValueError(f"{page}: the markers {begin} and {end} are missing")
    head, rest = text.split(begin, 1)
    _old, tail = rest.split(end, 1)
    page.write_text(f"{head}{begin}\n{content}\n{end}{tail}")


PARAMS_BEGIN, PARAMS_END = "<!-- params:begin -->", "<!-- params:end -->"


def parameter_tables() -> str:
    """docs/reference.md's parameter tables, from each node's own declarations (what --help prints)."""
    from ehgo_control.controller_node import PARAMS as CONTROLLER
    from ehgo_control.recording.recorder_node import PARAMS as RECORDER
    from ehgo_control.trajectory_node import PARAMS as TRAJECTORY
    from ehgo_control.viewing.foxglove_live import PARAMS as LIVE
    from qarm_sim.sim_node import PARAMS as SIM

    out = []
    for exe, params in (("qarm_sim", SIM), ("ehgo_controller", CONTROLLER), ("trajectory", TRAJECTORY),
                        ("recorder", RECORDER), ("foxglove_live", LIVE)):
        out += [f"#### `{exe}`", "", "| parameter | default | meaning |", "|---|---|---|"]
        for name, (default, desc) in params.items():
            out.append(f"| `{name}` | `{default!r}` | {desc.replace('|', '/')} |")
        out.append("")
    return "\n".join(out)


def main() -> int:
    """Regenerate docs/reference.md's parameter tables."""
    page = Path(__file__).resolve().parents[2] / "docs" / "reference.md"
    replace_block(page, PARAMS_BEGIN, PARAMS_END, parameter_tables())
    print(f"parameter tables updated ({page})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
