"""`scripts/robustness`: every controller of `--all` on the same N uncertain twins, in batch mode.

The twins come from a distributions file (config/robustness/default.yaml, see monte_carlo).
The work is cut into chunks of twins (one run_sweep each) and run
- in this process (the default),
- on a local Dask cluster (`--workers N`: dask.distributed.LocalCluster), or
- on any Dask scheduler (`--scheduler tcp://host:8786`: a lab's machines, or SLURM/PBS
  through dask-jobqueue; docs/robustness.md shows how).
The results are the same, bit for bit, whatever the layout. Out: robustness.json, a CDF
figure of the tool error, a Markdown table, and a scenario file for each of the worst
twins, which `run_experiment --scenario FILE` re-runs through ROS.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import yaml
from tqdm import tqdm

from ehgo_control.control.controllers import MODES, compared, display_name, load_factory, verdict_pair
from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.experiment.studies import monte_carlo as mc
from ehgo_control.experiment.studies.cluster import dask_client, layout
from qarm_ros.files import config_dir
from qarm_ros.provenance import docs_dir, generated_by

BEGIN, END = "<!-- robustness:begin -->", "<!-- robustness:end -->"
WORST = 3

Job = tuple[str, str, int, list[dict[str, Any]]]  # controller, gains, first twin, its chunk of twins


def jobs(dist: mc.Distributions, n: int, controllers: Sequence[tuple[str, str]]) -> list[Job]:
    sims = dist.twins(n)
    return [(c, g, i, sims[i:i + dist.chunk]) for c, g in controllers for i in range(0, n, dist.chunk)]


def _run(job: Job, values: dict[str, Any], dist: mc.Distributions,
         reference: Any) -> tuple[list[dict[str, Any]], float]:
    controller, _gains, _first, sims = job
    return mc.run_chunk(controller, values, sims, dist.duration_s, dist.transient_s, dist.claims, reference)


Scores = dict[tuple[str, str], list[dict[str, Any]]]


def evaluate(dist: mc.Distributions, n: int, controllers: Sequence[tuple[str, str]], client: Any = None,
             progress: bool = True, factories: dict[str, str] | None = None) -> Scores:
    """Scores per (controller, gains), twin 0 first; in this process, or on `client`'s Dask cluster.

    ("own", NAME) runs the user's controller made by factories[NAME] ("module:Name" or "file.py:Name").
    """
    return evaluate_all([dist], n, controllers, client, progress, factories)[0]


def evaluate_all(dists: Sequence[mc.Distributions], n: int, controllers: Sequence[tuple[str, str]],
                 client: Any = None, progress: bool = True, factories: dict[str, str] | None = None,
                 desc: str = "robustness", unit: str = "twin") -> list[Scores]:
    """evaluate() of each of `dists` (a study's points), all submitted at once: one progress bar, each
    reference sampled and scattered once, no worker idle between the points."""
    factories = factories or {}
    work = [(d, job) for d, dist in enumerate(dists) for job in jobs(dist, n, controllers)]
    values = {(c, g): ({"factory": factories[g]} if c == "own" else controller_values(g)) for c, g in controllers}
    done: dict[int, list[dict[str, Any]]] = {}
    with tqdm(total=len(dists) * n * len(controllers), unit=unit, desc=desc, disable=not progress,
              file=sys.stderr, dynamic_ncols=True) as bar:
        for index, scores in _results(work, values, dists, client):
            done[index] = scores
            bar.update(len(scores))
    out: list[Scores] = [{c: [] for c in controllers} for _ in dists]
    for index, (d, (c, g, _first, _sims)) in enumerate(work):
        out[d][(c, g)].extend(done[index])
    return out


def _results(work: list[tuple[int, Job]], values: dict[tuple[str, str], dict[str, Any]],
             dists: Sequence[mc.Distributions], client: Any) -> Iterator[tuple[int, list[dict[str, Any]]]]:
    references = {s: mc.reference_for(s) for s in {d.duration_s for d in dists}}  # sampled once per duration
    if client is None:
        for index, (d, job) in enumerate(work):
            yield index, _run(job, values[job[:2]], dists[d], references[dists[d].duration_s])[0]
        return
    from dask.distributed import as_completed

    # Keys of their own: with the content's hash, a caller that scatters the same reference again while the
    # last call's release is in flight loses it (dask/distributed#4612).
    shared = {s: client.scatter(r, broadcast=True, hash=False) for s, r in references.items()}
    futures = {client.submit(_run, job, values[job[:2]], dists[d], shared[dists[d].duration_s], pure=False): index
               for index, (d, job) in enumerate(work)}
    for future in as_completed(futures):
        yield futures[future], future.result()[0]


def report(dist: mc.Distributions, n: int, results: dict[tuple[str, str], list[dict[str, Any]]],
           out: Path, wall_s: float, layout: str) -> dict[str, Any]:
    """Write robustness.json, the CDF figure, the table and the worst twins' scenario files."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "scores.json").write_text(json.dumps({f"{c}/{g}": s for (c, g), s in results.items()}))  # first: kept
    sims = dist.twins(n)
    worst_dir = out / "worst"
    worst_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {}
    for (c, g), scores in results.items():
        label = f"{c}/{g}"
        entry = mc.summarise(scores)
        entry["worst"] = []
        for i in mc.worst(scores, WORST):
            path = worst_dir / f"{c}_{Path(g).stem if g.endswith('.yaml') else g}_twin{i}.yaml"  # a file: its name
            path.write_text(yaml.safe_dump(mc.scenario_for(sims[i], f"twin {i}", dist), sort_keys=False))
            how = (f"--controller-exe '<the command that starts your {g} node>'" if c == "own" else
                   f"--controller {c} --gains {g}")
            entry["worst"].append({"twin": i, "ee_error_max_mm": 1000.0 * scores[i]["ee_error_max_m"],
                                   "ee_error_max_t_s": scores[i]["ee_error_max_t_s"],
                                   "sim": sims[i], "scenario_file": str(path),
                                   "rerun": f"./scripts/run_experiment --scenario {path} {how}"})
        summary[label] = entry
    data = {"distributions": dist.source, "seed": dist.seed, "twins": n, "duration_s": dist.duration_s,
            "transient_s": dist.transient_s, "claims": dist.claims, "layout": layout, "wall_s": wall_s,
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"), "summary": summary,
            "scores": {f"{c}/{g}": s for (c, g), s in results.items()}}
    (out / "robustness.json").write_text(json.dumps(data, indent=1))
    (out / "robustness.md").write_text(table(data) + "\n")
    cdf_figure(results, out / "robustness_cdf.png", n)
    return data


def table(data: dict[str, Any]) -> str:
    """The Markdown table of a robustness.json."""
    rows = ["| controller | tool error p50 / p95 / max (mm) | p95's 95 % interval (mm) | "
            "worst joint error p95 (mrad) | TV(u) p50 / p95 (1/s) | twins meeting the paper's claims |",
            "|---|---|---|---|---|---|"]
    for label, s in data["summary"].items():
        ee = s["ee_error_max_mm"]
        low, high = s["ee_error_p95_interval_mm"]
        joint = max(v["p95"] for v in s["joint_error_max_rad"].values()) * 1000.0
        tv = s["u_tv_per_s"]
        tv_text = f"{tv['p50']:.0f} / {tv['p95']:.0f}" if tv else "- (servo's own loop)"
        rows.append(f"| {label} | {ee['p50']:.2f} / {ee['p95']:.2f} / {ee['max']:.2f} | {low:.2f}-{high:.2f} | "
                    f"{joint:.1f} | {tv_text} | {s['meets_claims_count']} of {s['twins']} |")
    return "\n".join(rows)


def cdf_figure(results: dict[tuple[str, str], list[dict[str, Any]]], path: Path, n: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (c, g), scores in results.items():
        x = np.sort([1000.0 * s["ee_error_max_m"] for s in scores])
        ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=f"{c}/{g}")
    ax.axvline(10.0, color="k", ls=":", lw=0.8, label="paper's bound (10 mm)")
    ax.set(xscale="log", xlabel="max tool error after the transient (mm)", ylabel="share of twins",
           title=f"Tool error over {n} uncertain twins")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def update_docs(data: dict[str, Any], out: Path, docs: Path | None = None, options: str = "") -> None:
    """docs/robustness.md's generated block and figure, and the README's one line; `options`: the command's
    other options that shaped the run (a subset of controllers), named in the block's first line."""
    docs = docs or docs_dir()
    figures = docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    (figures / "robustness_cdf.png").write_bytes((out / "robustness_cdf.png").read_bytes())
    minutes = data["wall_s"] / 60.0
    command = f"./scripts/robustness --twins {data['twins']}{options} --update-docs"
    worst_lines = []
    for label, s in data["summary"].items():
        w = s["worst"][0]
        sim = ", ".join(f"{k} {_short(v)}" for k, v in w["sim"].items())
        worst_lines.append(f"- {label}: twin {w['twin']}, {w['ee_error_max_mm']:.2f} mm at "
                           f"{w['ee_error_max_t_s']:.2f} s: {sim}")
    block = "\n".join([
        "", f"{generated_by(command)} ({data['layout']}, {minutes:.1f} min of wall time on this machine); "
        f"{data['duration_s']:g} s per twin, scored after {data['transient_s']:g} s.", "", table(data), "",
        "![CDF of the tool error](figures/robustness_cdf.png)", "", "Worst twin of each controller:", "",
        *worst_lines, ""])
    replace_block(docs / "robustness.md", BEGIN, END, block)
    pair = verdict_pair({(c, g) for c, _, g in (label.partition("/") for label in data["summary"])})
    if pair is not None:
        c, gains = pair
        main, pid = data["summary"][f"{c}/{gains}"], data["summary"][f"pid/{gains}"]
        name = display_name(c)
        line = (f"- Over {data['twins']} uncertain twins ([docs/robustness.md](docs/robustness.md)), {gains} gains: "
                f"tool error p95 {main['ee_error_max_mm']['p95']:.2f} mm for the {name} (95 % interval "
                f"{main['ee_error_p95_interval_mm'][0]:.2f}-{main['ee_error_p95_interval_mm'][1]:.2f}), "
                f"{pid['ee_error_max_mm']['p95']:.2f} mm for the PID, at a median TV(u) of "
                f"{main['u_tv_per_s']['p50']:.0f} and {pid['u_tv_per_s']['p50']:.0f} per s; "
                f"{main['meets_claims_count']} and {pid['meets_claims_count']} of the {data['twins']} twins meet the "
                "paper's bounds.")
        replace_block(docs.parent / "README.md", BEGIN, END, line)


def _short(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="robustness", description=__doc__.splitlines()[0])
    ap.add_argument("--twins", type=int, default=64, help="N, the number of twins drawn (default 64)")
    ap.add_argument("--file", type=Path, default=None,
                    help="distributions file (default config/robustness/default.yaml)")
    ap.add_argument("--seed", type=int, default=None, help="draw under this seed in place of the file's (the "
                    "training twins of config/tuning/train_twins.yaml: --twins 24 --seed 7)")
    ap.add_argument("--workers", type=int, default=0, help="run on a LocalCluster of this many worker processes")
    ap.add_argument("--scheduler", default=None, help="run on the Dask scheduler at this address (tcp://host:8786)")
    ap.add_argument("--controllers", nargs="+", default=None, metavar="CONTROLLER/GAINS",
                    help="a subset, e.g. ehgo/tuned pid/tuned (default: those of --all)")
    ap.add_argument("--controller-class", default=None, metavar="MODULE:NAME",
                    help="your own controller in batch mode: a class or function (module:Name or file.py:Name) "
                    "that returns an object with step(stamp_ns, y, ref) -> ControlStep")
    ap.add_argument("--controller-name", default=None, help="with --controller-class: its name in the table")
    ap.add_argument("--duration", type=float, default=None, help="sim seconds per twin (default: the file's)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default runs/robustness_<time>)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--update-docs", action="store_true", help="write docs/robustness.md and the README's line")
    args = ap.parse_args(argv)
    try:
        dist = mc.load(args.file or config_dir() / "robustness" / "default.yaml")
        if args.duration is not None:
            dist = dist.with_duration(args.duration)
        if args.seed is not None:
            if args.seed < 0:
                raise mc.DistributionError(f"--seed must be >= 0, got {args.seed}")
            dist = dist.with_seed(args.seed)
        if args.twins < 1:
            raise mc.DistributionError(f"--twins must be >= 1, got {args.twins}")
        controllers = _controllers(args.controllers)
        factories: dict[str, str] = {}
        if args.controller_class:
            name = args.controller_name or args.controller_class.rpartition(":")[2]
            load_factory(args.controller_class)  # refused here, in one line, rather than on a worker
            factories[name] = args.controller_class
            controllers.append(("own", name))
    except (mc.DistributionError, ValueError) as exc:
        print(f"robustness: error: {exc}", file=sys.stderr)
        return 2
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = (args.out or Path("runs") / f"robustness_{stamp}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    where = layout(args.workers, args.scheduler)
    print(f"robustness: {args.twins} twins x {len(controllers)} controllers, {dist.duration_s:g} s each, "
          f"{where}; results in {out}", flush=True)
    with dask_client(args.workers, args.scheduler) as client:
        t0 = time.perf_counter()
        results = evaluate(dist, args.twins, controllers, client, progress=not args.no_progress, factories=factories)
    data = report(dist, args.twins, results, out, time.perf_counter() - t0, where)
    print(table(data))
    for label, s in data["summary"].items():
        w = s["worst"][0]
        print(f"worst for {label}: twin {w['twin']} ({w['ee_error_max_mm']:.2f} mm); re-run it through ROS: "
              f"{w['rerun']}")
    print(f"results: {out / 'robustness.json'}, figure: {out / 'robustness_cdf.png'}")
    if args.update_docs:
        options = (f" --seed {args.seed}" if args.seed is not None else "") + (
            f" --controllers {' '.join(args.controllers)}" if args.controllers else "")
        update_docs(data, out, options=options)
        print("docs/robustness.md and the README's robustness line updated")
    return 0


def _controllers(names: list[str] | None) -> list[tuple[str, str]]:
    if not names:
        return list(compared())
    out = []
    for name in names:
        c, _, g = name.partition("/")
        if c not in MODES:
            raise ValueError(f"--controllers: unknown controller {c!r}; known: {list(MODES)}")
        controller_values(g or "tuned")  # a gain set that does not exist is refused here, in one line
        out.append((c, g or "tuned"))
    return out


if __name__ == "__main__":
    sys.exit(main())
