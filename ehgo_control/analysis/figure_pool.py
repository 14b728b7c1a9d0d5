"""A run's figures drawn side by side in worker processes that were made ready while the run stepped.

Drawing the five figures of a run (analysis.figures) takes about 2.7 s on one core, and importing
matplotlib about 0.8 s more; after a run the cores are free. `FigurePool.warm()` starts a forkserver
that imports analysis.figures (and matplotlib) and its workers, in the background, while the loop
steps; `draw()` then gives each worker figures to draw, and the caller waits only for the slowest.
A worker that fails (or a pool that cannot start) costs nothing but the time: the figures are then
drawn here, one after another, as without a pool.

multiprocessing's workers import the caller's main module again (as __mp_main__): a script without a
main guard would run twice. So the pool runs only under the package's own commands (`python -m
ehgo_control...`, guarded) or where the main module is no file (`python -c`, a notebook).
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import sys
import threading
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

from ehgo_control.analysis.figure_names import FIGURES, check_names

PRELOAD = "ehgo_control.analysis.figure_warm"  # figures imported and warmed up in the forkserver
WORKERS = 2
# Seconds each figure took to draw on one core (a 16 s run, 4 joints). The pool hands out the heaviest
# first, so that the slowest is not the last to start: the five took 0.98-1.00 s on two workers so,
# 1.08-1.09 s in FIGURES' order (fig8_control last), measured here.
DRAW_S = {"fig8_control": 0.63, "fig5_estimates": 0.40, "fig4_joints": 0.24, "fig6_xy": 0.20, "fig3_path": 0.16}


def heaviest_first(names: Sequence[str]) -> list[str]:
    """`names` in the order the pool hands them out (DRAW_S, largest first; unknown ones last)."""
    return sorted(names, key=lambda n: -DRAW_S.get(n, 0.0))


def _ready() -> int:
    """A worker's first task: matplotlib imported (the forkserver's preload), its fonts and mathtext loaded
    (a small figure drawn to memory), so that the first figure of a run pays for none of it."""
    from ehgo_control.analysis.figures import warm_up  # matplotlib: preloaded in a worker

    warm_up()
    return os.getpid()


def _draw_here(run: Any, sigma: Any, out: Path, title: str, names: Sequence[str]) -> dict[str, str]:
    """analysis.figures.draw in this process: a worker's task, or the fallback without one."""
    from ehgo_control.analysis.figures import draw  # matplotlib: preloaded in a worker, here only when needed

    return draw(run, sigma, out, title, names)


def main_is_safe() -> bool:
    """Whether workers may import the main module again (see the module's docstring)."""
    main = sys.modules.get("__main__")
    name = str(getattr(getattr(main, "__spec__", None), "name", "") or "")
    return name.startswith("ehgo_control.") or (main is not None and not hasattr(main, "__file__"))


class FigurePool:
    """Up to WORKERS processes for a run's figures (none on a machine with one core)."""

    def __init__(self, workers: int = WORKERS) -> None:
        self.workers = max(0, min(workers, (os.cpu_count() or 1)))
        self._pool: ProcessPoolExecutor | None = None
        self._starting: threading.Thread | None = None

    def warm(self) -> None:
        """Start the workers in the background (they import matplotlib while the caller goes on); at most once."""
        if self._pool is not None or self._starting is not None or self.workers < 2:
            return
        if not main_is_safe():
            self.workers = 0
            return
        self._starting = threading.Thread(target=self._start, name="figure_pool", daemon=True)
        self._starting.start()

    def _start(self) -> None:
        """warm's thread: the forkserver and the workers (a submit waits for the forkserver's imports)."""
        try:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload([PRELOAD])
            pool = ProcessPoolExecutor(self.workers, mp_context=ctx)
            for _ in range(self.workers):
                pool.submit(_ready)
            self._pool = pool
        except (OSError, ValueError, RuntimeError) as exc:
            sys.stderr.write(f"note: figures drawn in this process ({exc})\n")
            self.workers = 0

    def started(self) -> ProcessPoolExecutor | None:
        """The workers once warm's thread has started them (waited for), or None without any."""
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        return self._pool

    def draw(self, run: Any, sigma: Any, out: Path, title: str, which: Sequence[str] = FIGURES) -> dict[str, str]:
        """analysis.figures.draw, each figure in a worker (in this process without a pool, or if one fails)."""
        names = check_names(which)
        self.warm()
        pool = self.started()
        if pool is None or len(names) < 2:
            return _draw_here(run, sigma, out, title, names)
        out.mkdir(parents=True, exist_ok=True)
        futures: dict[str, Future[dict[str, str]]] = {}
        drawn: dict[str, str] = {}
        try:
            for n in heaviest_first(names):
                futures[n] = pool.submit(_draw_here, run, sigma, out, title, [n])
        except Exception as exc:  # a pool already broken: no more workers
            sys.stderr.write(f"note: figures drawn in this process (workers: {exc})\n")
            self.close(wait=False)
        for name in names:
            try:
                drawn.update(futures[name].result())
            except OSError:  # the file could not be written (a full disk): here it would fail the same
                raise
            except Exception as exc:  # not submitted, or its worker failed: drawn here
                if name in futures:
                    sys.stderr.write(f"note: figure {name} drawn in this process (worker: {exc})\n")
                drawn.update(_draw_here(run, sigma, out, title, [name]))
        return {n: drawn[n] for n in names}

    def close(self, wait: bool = True) -> None:
        pool = self.started()
        if pool is not None:
            pool.shutdown(wait=wait, cancel_futures=True)
            self._pool, self.workers = None, 0


_SHARED: FigurePool | None = None


def close_shared() -> None:
    """Close this process's pool, if it made one: a command's last step. (At the interpreter's exit a pool
    still starting would be cut short by concurrent.futures' own exit hook, its workers' starts failing.)"""
    if _SHARED is not None:
        _SHARED.close()


def shared() -> FigurePool:
    """This process's pool (one for every run it makes), closed when the process exits."""
    global _SHARED
    if _SHARED is None:
        _SHARED = FigurePool()
        atexit.register(_SHARED.close)
    return _SHARED
