"""The names and files of a run's figures (analysis.figures draws them), without matplotlib."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

FIGURES = ("fig3_path", "fig4_joints", "fig5_estimates", "fig6_xy", "fig8_control")


def figure_path(out: Path, name: str) -> Path:
    return out / f"{name}.png"


def check_names(which: Sequence[str]) -> list[str]:
    """`which` in FIGURES' order; ValueError naming an unknown figure."""
    unknown = sorted(set(which) - set(FIGURES))
    if unknown:
        raise ValueError(f"unknown figure(s) {unknown}: choose from {list(FIGURES)}")
    return [f for f in FIGURES if f in which]
