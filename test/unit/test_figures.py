"""The run figures' drawing of long series (analysis.figures): reduced to the pixels, drawn the same."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from ehgo_control.analysis import figures
from ehgo_control.analysis.figures import _m4, _series, plt


def _pixels(draw) -> np.ndarray:
    fig, ax = plt.subplots(figsize=(9, 2.5))
    draw(ax)
    ax.set(xlim=(0.0, 16.0), ylim=(-4.0, 4.0))
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba(), dtype=np.float64)[..., :3]
    plt.close(fig)
    return image


def test_a_long_noisy_series_is_drawn_from_a_few_points_per_pixel_and_looks_the_same():
    """A 16 s run at 500 Hz of noise on a sine (the worst case for a line's drawing): _series keeps about 4
    samples per pixel column, and the image differs from the whole series' in under 1 % of its pixels (every
    other sample: 6 %)."""
    rng = np.random.default_rng(1)
    t = np.arange(8001) * 0.002
    y = np.sin(2.0 * np.pi * 0.5 * t) + rng.normal(0.0, 1.0, t.size)
    whole = _pixels(lambda ax: ax.plot(t, y, "C0", lw=1))
    reduced = _pixels(lambda ax: _series(ax, t, y, "C0", lw=1))
    differ = np.mean(np.abs(whole - reduced).max(axis=-1) > 64.0)
    assert differ < 0.01, differ
    fig, ax = plt.subplots(figsize=(9, 2.5))
    width = ax.get_position().width * 9 * figures.DPI
    plt.close(fig)
    xs, ys = _m4(t, y, width)
    assert len(xs) <= 4 * np.ceil(width) < len(t) / 2
    assert ys.max() == y.max() and ys.min() == y.min() and xs[0] == t[0] and xs[-1] == t[-1]


def test_a_short_series_or_one_with_gaps_keeps_what_it_has():
    t = np.arange(100) * 0.01
    y = np.cos(t)
    xs, ys = _m4(t, y, 800.0)
    assert xs is t and ys is y
    t = np.arange(20000) * 0.002
    y = np.sin(t)
    y[5000:5100] = np.nan
    xs, ys = _m4(t, y, 500.0)
    assert len(xs) <= 2000 and np.nanmax(ys) == np.nanmax(y) and np.nanmin(ys) == np.nanmin(y)
