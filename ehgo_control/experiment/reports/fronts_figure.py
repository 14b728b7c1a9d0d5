"""The fronts figure of scripts/tune (docs/figures/tuning_fronts*.png): every trial, each front, the gains written."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any


def plot_xy(values: Sequence[float]) -> tuple[float, float]:
    """A trial's objectives (tool error mm, TV of u 1/s) as the fronts figure's point: (TV, error)."""
    return float(values[1]), float(values[0])


def draw_fronts(fronts: dict[str, dict[str, Any]], path: Path, marks: dict[str, Any] | None = None) -> Any:
    """Every trial, each front and the gains written (a star), all through plot_xy; returns the figure's axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    for k, (controller, f) in enumerate(fronts.items()):
        colour = f"C{k}"
        xs, ys = zip(*(plot_xy(p) for p in f["points"]), strict=True)
        ax.scatter(xs, ys, s=8, color=colour, alpha=0.25)
        fx, fy = zip(*sorted(plot_xy(f["points"][i]) for i in f["front"]), strict=True)
        ax.step(fx, fy, where="post", color=colour, lw=1.5, label=f"{controller}: front of {len(f['all'])} trials")
        mark = (marks or {}).get(controller, f["compromise"])
        sx, sy = plot_xy(mark.values)
        ax.scatter([sx], [sy], s=80, marker="*", color=colour, edgecolor="k", zorder=5)
    ax.set(xscale="log", yscale="log", xlabel="worst-case total variation of u (1/s)",
           ylabel="worst-case max tool error (mm)", title="Tuned fronts (star: the gains written)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return ax
