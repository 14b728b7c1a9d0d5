"""`scripts/analyze_run RUN [RUN ...]`: metrics.json, the paper's figures and a claims table.

One pipeline, each stage taking the previous one's result: load (analysis.run) -> measure
(analysis.measure) -> draw (analysis.figures) -> report (analysis.report). With one run it
writes `metrics.json` and `figures/` next to the recording and prints what the paper claims
against what the run measured. With several it also prints them side by side and draws
overlaid errors. The readers (analysis.run, .measure, .report) are imported where they are used:
the command starts its figure workers first, and they import matplotlib while this process reads:
before the command imports anything of numpy's size (the video options are parsed without it).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ehgo_control.analysis import figure_pool
from ehgo_control.analysis.figure_names import FIGURES
from ehgo_control.analysis.figure_pool import FigurePool
from ehgo_control.viewing.video_options import VideoError, VideoOptions, add_video_options, video_options
from qarm_ros.files import replace_text

if TYPE_CHECKING:
    from ehgo_control.analysis.run import Run


def analyze(path: Path, figures: bool = True, quiet: bool = False, video: VideoOptions | None = None,
            run: Run | None = None, export: Sequence[str] = (), which: Sequence[str] = FIGURES,
            pool: FigurePool | None = None) -> dict[str, Any]:
    """The whole pipeline for one run (read from `path` unless given): its metrics, with the paths written;
    `export`: formats of analysis.export to write the run's frame in (RUN/export/); `which`: the figures drawn;
    `pool`: worker processes that draw them (analysis.figure_pool), else this process does."""
    from ehgo_control.analysis.measure import measure  # the readers: see the module's docstring
    from ehgo_control.analysis.report import claims_table  # (as measure)
    from ehgo_control.analysis.run import load  # (as measure)
    from ehgo_control.recording.mcap_files import FAULT_FILE  # (as measure)

    run = run or load(path)
    measured = measure(run)
    metrics = measured.values
    folder = run.folder
    if export:
        from ehgo_control.analysis.export import export_run  # pandas and pyarrow: only for exports
        from ehgo_control.analysis.runs import RecordedRun  # pandas: only for exports

        rec = RecordedRun(run, measured)
        metrics["exports"] = [str(export_run(rec, fmt)) for fmt in export]
    if (folder / FAULT_FILE).is_file():  # the runner's: the fault that stopped the run
        metrics["fault"] = (folder / FAULT_FILE).read_text().strip()
    out = folder / "metrics.json"
    error = _write_metrics(out, metrics)  # before the figures: a disk they fill keeps the metrics
    if figures:
        title = f"{metrics['scenario']} / {metrics['gains']}"
        try:
            if pool is not None:
                metrics["figures"] = pool.draw(run.data, measured.sigma, folder / "figures", title, which)
            else:
                from ehgo_control.analysis.figures import draw_all  # matplotlib: only when figures are drawn

                metrics["figures"] = draw_all(run, measured, folder / "figures", title, which)
        except OSError as exc:  # a full disk: the metrics are still written, the figures said missing
            metrics["figures_error"] = f"figures not written: {exc.strerror or exc} ({exc.filename or folder})"
        if _write_metrics(out, metrics) is None:  # with the figures' paths; else the first file stays
            error = None
    if error is None:
        metrics["metrics_path"] = str(out)
    else:
        metrics["metrics_error"] = f"metrics not written: {error} ({out})"
    data = run.data
    if not quiet:
        if data.recovered:
            print(f"note: {path} was not finished (killed?); read the recovered copy in {folder / 'recovered'}")
        if data.segments > 1:
            print(f"note: the sim was reset during this run; analysed {metrics['analysed_segment']}")
        for c in data.parameter_changes:
            print(f"note: at sim time {c['sim_time']:.3f} s {c['node']} set {c['name']} = {c['value']}")
        print(claims_table(metrics))
        print(f"metrics: {out}" if error is None else f"note: {metrics['metrics_error']}")
        if "figures_error" in metrics:
            print(f"note: {metrics['figures_error']}")
        for written in metrics.get("exports", []):
            print(f"export:  {written}")
    if video is not None:  # last, from the run read above: a failed video loses nothing else
        from ehgo_control.viewing.video import write_video  # numpy and MuJoCo's renderer: only for a video

        try:
            metrics["video"] = str(write_video(data, folder, video))
        except VideoError as exc:
            metrics["video_error"] = str(exc)
    return metrics


def _write_metrics(out: Path, metrics: dict[str, Any]) -> str | None:
    """metrics.json replaced whole or not at all; why not (a full disk), and what was there stays."""
    try:
        replace_text(out, json.dumps(metrics, indent=2, default=str))
    except OSError as exc:
        return str(exc.strerror or exc)
    return None


def export_results(path: Path, formats: Sequence[str]) -> bool:
    """Export `path` as a results table when it is one (analysis.export.results_file); False otherwise."""
    from ehgo_control.analysis import export  # pandas and pyarrow: only for exports

    results = export.results_file(path)
    if results is None:
        return False
    kind, rows, info = export.results_rows(results)
    for fmt in formats:
        print(f"export:  {export.export_table(rows, kind, fmt, results.parent / 'export', info)}")
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="analyze_run", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders or .mcap files; with --export also results "
                    "(robustness.json, summary.json of --all, verdict.json of tune --compare, or their folders)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--figures", nargs="+", default=list(FIGURES), choices=FIGURES, metavar="FIGURE",
                    help=f"only these figures (default all: {' '.join(FIGURES)})")
    ap.add_argument("--out", type=Path, default=None, help="where a comparison of several runs goes")
    ap.add_argument("--export", nargs="+", default=[], choices=("parquet", "csv", "mat"), metavar="FORMAT",
                    help="also write the run's samples as parquet (pandas), csv and/or mat (MATLAB) in RUN/export/")
    add_video_options(ap)
    args = ap.parse_args(argv)
    results: list[tuple[Run, dict[str, Any]]] = []
    failed = 0
    try:
        video = video_options(args)
    except VideoError as exc:
        print(f"analyze_run: error: {exc}", file=sys.stderr)
        return 1
    pool = None
    if not args.no_figures and len(args.figures) > 1:
        pool = figure_pool.shared()
        pool.warm()  # its workers import matplotlib while this process reads the first run
    from ehgo_control.analysis.report import markdown_table, summary_row  # the readers, after the pool started
    from ehgo_control.analysis.run import load  # (as report)
    from ehgo_control.recording.mcap_files import RunReadError  # (as report)

    try:
        for p in args.runs:
            if args.export and export_results(p, args.export):  # a table of results: exported, nothing to analyse
                continue
            try:
                run = load(p)
                metrics = analyze(p, figures=not args.no_figures, video=video, run=run, export=args.export,
                                  which=args.figures, pool=pool)
                results.append((run, metrics))
                if "video_error" in metrics:
                    raise VideoError(metrics["video_error"])
                if "video" in metrics:
                    print(f"video:   {metrics['video']}")
            except (RunReadError, VideoError) as exc:
                print(f"analyze_run: error: {exc}", file=sys.stderr)
                failed += 1
        if len(results) > 1:
            rows = [summary_row(m) for _r, m in results]
            print(markdown_table(rows))
            if not args.no_figures:
                from ehgo_control.analysis.figures import draw_comparison  # matplotlib: only for figures

                out = args.out or Path(args.runs[0]).parent
                print(draw_comparison([(f"{m['scenario']}/{m['gains']}", r.data) for r, m in results], out))
    finally:
        figure_pool.close_shared()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
