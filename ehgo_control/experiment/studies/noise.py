"""`scripts/noise_study`: tool error against encoder noise and the speed reading's delay, every controller.

Issue 26's experiment, in batch mode on the twin. A point is a scenario (its `sim:`), a level of
Gaussian encoder noise in counts on top of the 12-bit quantisation, and the speed reading's delay
in periods (the twin's speed_delay_steps; an observer that models the reading keeps assuming its
own kalman_delay_steps, so the delay sweep shows what a wrong guess costs). Each point runs
`seeds` twins whose noise seeds are drawn from (SEED, i): other seeds than the tuner's (its
training set's scenarios fix seed 1), and by default a scenario it scores without noise
(disturbance) is run with it, and one it never saw (disturbance-joint-2). Per point and controller:
the max and the RMS tool error after the transient and the effort (total variation of u per
second, the share of u's power above 20 Hz), each as a mean over the seeds with a 95 % interval
(Student's t, scipy.stats). Out: noise.json, a figure, a Markdown table, and per variant and its
equally informed opponent (PAIRS) the points where it is behind; `--update-docs` rewrites
docs/noise.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ehgo_control import scenarios
from ehgo_control.control.controllers import MODES
from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.experiment.studies import monte_carlo as mc
from ehgo_control.experiment.studies.cluster import dask_client, layout
from ehgo_control.experiment.studies.robustness import evaluate_all
from ehgo_control.experiment.studies.tuning import head_to_head
from qarm_ros.provenance import docs_dir, generated_by, git_commit
from qarm_sim.twin import TwinConfig

LEVELS = (0.0, 0.5, 1.0, 2.0, 3.0)  # encoder noise, counts (std) before quantisation
DELAYS = (0, 1, 2, 4)  # the speed reading's delay (periods), swept at DELAY_NOISE counts
DELAY_NOISE = 2.0
SCENARIOS = ("nominal", "disturbance", "disturbance-joint-2")  # the last one neither tuner saw
SEED = 2612  # the twins' noise seeds come from (SEED, i)
METRICS = ("ee_error_max_mm", "ee_error_rms_mm", "u_tv_per_s", "u_power_above_20hz")
BEGIN, END = "<!-- noise:begin -->", "<!-- noise:end -->"
# LABEL=MODE/GAINS: the tuner's picks (docs/tuning.md): the EHGO and the PID at matched effort
# (ehgo_robust.yaml), the Kalman filter with the gated internal model and its PID, both on the speed reading
# and the identified friction (robust.yaml), the same pair without the tone (friction_robust.yaml), the cascade
# ESO and the model-assisted EHGO
DEFAULT_CONTROLLERS = ("ehgo=ehgo/ehgo_robust", "pid=pid/ehgo_robust", "kalman=kalman/robust",
                       "pid_speed=pid/robust", "kalman_friction=kalman/friction_robust.yaml",
                       "pid_friction=pid/friction_robust.yaml", "cascade=cascade/cascade_robust.yaml",
                       "model=model/model_robust.yaml")
# (variant, its equally informed opponent): the pairs issue 26's target compares, where both are in the line-up
PAIRS = (("kalman", "pid_speed"), ("kalman_friction", "pid_friction"), ("ehgo", "pid"))


@dataclass(frozen=True)
class Point:
    scenario: str
    noise_counts: float
    delay_steps: int

    @property
    def key(self) -> str:
        return f"{self.scenario}/noise {self.noise_counts:g}/delay {self.delay_steps}"


@dataclass(frozen=True)
class Entry:
    """One controller of the study: its label, mode and gain set (a name or a params file)."""

    label: str
    mode: str
    gains: str


def parse_controllers(specs: Sequence[str]) -> list[Entry]:
    """LABEL=MODE/GAINS (or MODE/GAINS) each, GAINS as gain_files.gains_path takes it. ValueError if bad."""
    out = []
    for spec in specs:
        label, _, rest = spec.rpartition("=")
        mode, _, gains = rest.partition("/")
        if mode not in MODES or mode == "position":
            raise ValueError(f"--controllers {spec!r}: the mode must be one of {[m for m in MODES if m != 'position']}")
        gains = gains or "tuned"
        controller_values(gains)  # refused now, in one line
        out.append(Entry(label or f"{mode}/{Path(gains).stem}", mode, gains))
    if len({e.label for e in out}) != len(out):
        raise ValueError("--controllers: two controllers share a label")
    return out


def points(scenario_names: Sequence[str], levels: Sequence[float] = LEVELS, delays: Sequence[int] = DELAYS,
           delay_noise: float = DELAY_NOISE) -> list[Point]:
    """The noise levels at the twin's own speed delay, then the delays at `delay_noise` counts."""
    own = TwinConfig().speed_delay_steps
    out = [Point(s, float(n), own) for s in scenario_names for n in levels]
    out += [Point(s, float(delay_noise), int(d)) for s in scenario_names for d in delays if d != own]
    return out


def distributions(point: Point, seeds: int, duration_s: float, transient_s: float) -> mc.Distributions:
    """The twins of one point: the scenario's sim parameters, the noise and the delay fixed, seeds drawn."""
    sim = {**scenarios.with_encoder_noise(scenarios.load(point.scenario).sim, point.noise_counts),
           "speed_delay_steps": point.delay_steps}
    unknown = sorted(set(sim) - mc.SIM_NAMES)
    if unknown:
        raise ValueError(f"scenario {point.scenario}: {unknown} cannot be set per twin")
    specs = [mc.Spec(k, "value", v) for k, v in sim.items()]
    return mc.Distributions(specs, seed=SEED, duration_s=duration_s, transient_s=transient_s,
                            chunk=max(1, min(seeds, 16)), source=point.key)


def interval(x: Sequence[float]) -> dict[str, float]:
    """Mean and its 95 % interval (Student's t over the seeds)."""
    from scipy import stats

    a = np.asarray(x, dtype=float)
    mean = float(a.mean())
    if len(a) < 2 or float(a.std()) == 0.0:
        return {"mean": mean, "low": mean, "high": mean, "n": len(a)}
    low, high = stats.t.interval(0.95, len(a) - 1, loc=mean, scale=stats.sem(a))
    return {"mean": mean, "low": float(low), "high": float(high), "n": len(a)}


def summarise(scores: Sequence[dict[str, Any]]) -> dict[str, Any]:
    values = {"ee_error_max_mm": [1000.0 * s["ee_error_max_m"] for s in scores],
              "ee_error_rms_mm": [1000.0 * s["ee_error_rms_m"] for s in scores],
              "u_tv_per_s": [s["u_tv_per_s"] for s in scores],
              "u_power_above_20hz": [s["u_power_above_20hz"] for s in scores]}
    return {k: interval(v) for k, v in values.items()}


def run(entries: Sequence[Entry], dists: Sequence[mc.Distributions], seeds: int, client: Any = None,
        progress: bool = True) -> dict[str, dict[str, Any]]:
    """point key (each distributions()'s source) -> label -> summarise() of its seeds; every run of every point
    submitted at once, under one progress bar."""
    every = evaluate_all(dists, seeds, [(e.mode, e.gains) for e in entries], client, progress, desc="noise_study",
                         unit="run")
    return {dist.source: {e.label: summarise(scores[(e.mode, e.gains)]) for e in entries}
            for dist, scores in zip(dists, every, strict=True)}


def table(data: dict[str, Any]) -> str:
    """Markdown: a row per point, per controller the max tool error's mean [95 % interval], RMS and TV(u)."""
    labels = data["controllers"]
    head = ("| scenario | noise (counts) | speed delay | " + " | ".join(f"{c}: max / RMS mm, TV(u) 1/s, >20 Hz"
                                                                  for c in labels) + " |")
    rows = [head, "|" + "---|" * (3 + len(labels))]
    for p in data["points"]:
        cells = []
        best = min(data["results"][p["key"]][c]["ee_error_max_mm"]["mean"] for c in labels)
        for c in labels:
            r = data["results"][p["key"]][c]
            m = r["ee_error_max_mm"]
            text = (f"{m['mean']:.2f} [{m['low']:.2f}, {m['high']:.2f}] / {r['ee_error_rms_mm']['mean']:.2f}, "
                    f"{r['u_tv_per_s']['mean']:.0f}, {100.0 * r['u_power_above_20hz']['mean']:.0f} %")
            cells.append(f"**{text}**" if m["mean"] == best else text)
        rows.append(f"| {p['scenario']} | {p['noise_counts']:g} | {p['delay_steps']} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def verdict(data: dict[str, Any]) -> list[str]:
    """Per PAIRS pair in the line-up: at how many points the variant's mean max tool error is at or below its
    opponent's, with a mean TV(u) no higher, and the points where it is not (issue 26's first target)."""
    lines = []
    for variant, opponent in PAIRS:
        if variant not in data["controllers"] or opponent not in data["controllers"]:
            continue
        res = [data["results"][p["key"]] for p in data["points"]]
        behind, calmer = head_to_head([(r[variant]["ee_error_max_mm"]["mean"], r[opponent]["ee_error_max_mm"]["mean"],
                                        r[variant]["u_tv_per_s"]["mean"], r[opponent]["u_tv_per_s"]["mean"])
                                       for r in res])
        worse = [f"{p['scenario']} at {p['noise_counts']:g} counts, delay {p['delay_steps']}"
                 for p in (data["points"][i] for i in behind)]
        n = len(data["points"])
        lines.append(f"- {variant} against {opponent}: tool error at or below at {n - len(worse)} of {n} points, "
                     f"TV(u) no higher at {calmer} of {n}" + (f"; behind at {'; '.join(worse)}." if worse else "."))
    return lines


def figure(data: dict[str, Any], path: Path) -> None:
    """Max tool error against noise (one panel per scenario) and against the speed reading's delay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    names = list(dict.fromkeys(p["scenario"] for p in data["points"]))
    fig, ax = plt.subplots(1, len(names) + 1, figsize=(5.0 * (len(names) + 1), 4.2), squeeze=False)
    own = TwinConfig().speed_delay_steps
    for i, scen in enumerate(names):
        for c in data["controllers"]:
            pts = [p for p in data["points"] if p["scenario"] == scen and p["delay_steps"] == own]
            x = [p["noise_counts"] for p in pts]
            m = [data["results"][p["key"]][c]["ee_error_max_mm"] for p in pts]
            ax[0][i].errorbar(x, [v["mean"] for v in m], yerr=[[v["mean"] - v["low"] for v in m],
                                                                [v["high"] - v["mean"] for v in m]],
                              capsize=3, marker="o", ms=3, label=c)
        ax[0][i].set(title=f"{scen}: speed delay {own}", xlabel="encoder noise (counts, std)",
                     ylabel="max tool error after 2 s (mm)", yscale="log")
    scen = names[0]
    for c in data["controllers"]:
        pts = sorted((p for p in data["points"] if p["scenario"] == scen and p["noise_counts"] == DELAY_NOISE),
                     key=lambda p: p["delay_steps"])
        ax[0][-1].plot([p["delay_steps"] for p in pts],
                       [data["results"][p["key"]][c]["ee_error_max_mm"]["mean"] for p in pts], marker="o", ms=3,
                       label=c)
    ax[0][-1].set(title=f"{scen}: {DELAY_NOISE:g} counts, the reading's delay", xlabel="speed delay (periods)",
                  ylabel="max tool error (mm, mean)", yscale="log")
    ax[0][0].legend(fontsize=7)
    for a in ax[0]:  # plain numbers at 1, 2 and 5 of each decade, not 6x10^0
        a.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        a.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        a.yaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def update_docs(data: dict[str, Any], out: Path, docs: Path | None = None) -> None:
    docs = docs or docs_dir()
    (docs / "figures").mkdir(parents=True, exist_ok=True)
    figure(data, docs / "figures" / "noise.png")
    page = docs / "noise.md"
    body = (f"{generated_by('scripts/noise_study --update-docs')} ({data['wall_s'] / 60.0:.1f} min of wall time)."
            "\n\n"
            f"{data['seeds']} seeds per point, {data['duration_s']:g} s each (scored after {data['transient_s']:g} s); "
            f"gain sets: {', '.join(f'{k} = {v}' for k, v in data['gain_sets'].items())}.\n\n"
            f"{table(data)}\n\n" + "".join(f"{line}\n" for line in verdict(data))
            + "\n![tool error against noise and delay](figures/noise.png)\n")
    replace_block(page, BEGIN, END, body)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="noise_study", description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS), metavar="LABEL=MODE/GAINS",
                    help="the line-up (default: " + " ".join(DEFAULT_CONTROLLERS) + ")")
    ap.add_argument("--seeds", type=int, default=10, help="twins (noise seeds) per point (default 10)")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--levels", nargs="+", type=float, default=list(LEVELS), help="noise levels, counts")
    ap.add_argument("--delays", nargs="+", type=int, default=list(DELAYS), help="speed delays, periods")
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per twin (default 10)")
    ap.add_argument("--workers", type=int, default=0, help="run on a LocalCluster of this many worker processes")
    ap.add_argument("--scheduler", default=None, help="run on the Dask scheduler at this address")
    ap.add_argument("--out", type=Path, default=Path("runs") / "noise")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--update-docs", action="store_true", help="rewrite docs/noise.md and its figure")
    args = ap.parse_args(argv)
    try:
        if args.seeds < 2:
            raise ValueError(f"--seeds must be >= 2 (an interval needs two), got {args.seeds}")
        if not args.duration > 2.0:
            raise ValueError(f"--duration must be > 2 s (the transient), got {args.duration}")
        if any(not (math.isfinite(n) and n >= 0.0) for n in args.levels) or any(d < 0 for d in args.delays):
            raise ValueError("--levels must be >= 0 counts and --delays >= 0 periods")
        entries = parse_controllers(args.controllers)
        for s in args.scenarios:
            scenarios.load(s)
        pts = points(args.scenarios, args.levels, args.delays)
        dists = [distributions(p, args.seeds, args.duration, 2.0) for p in pts]
    except (ValueError, scenarios.ScenarioError) as exc:
        print(f"noise_study: error: {exc}", file=sys.stderr)
        return 2
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    print(f"noise_study: {len(pts)} points x {len(entries)} controllers x {args.seeds} seeds, {args.duration:g} s "
          f"each, {layout(args.workers, args.scheduler)}; results in {out}", flush=True)
    t0 = time.perf_counter()
    with dask_client(args.workers, args.scheduler) as client:
        results = run(entries, dists, args.seeds, client, progress=not args.no_progress)
    data = {"commit": git_commit(), "seeds": args.seeds, "duration_s": args.duration, "transient_s": 2.0,
            "controllers": [e.label for e in entries],
            "gain_sets": {e.label: f"{e.mode}/{e.gains}" for e in entries},
            "points": [{"key": p.key, "scenario": p.scenario, "noise_counts": p.noise_counts,
                        "delay_steps": p.delay_steps} for p in pts],
            "results": results, "wall_s": time.perf_counter() - t0}
    (out / "noise.json").write_text(json.dumps(data, indent=2))
    figure(data, out / "noise.png")
    print(table(data))
    print("\n".join(verdict(data)))
    print(f"results: {out / 'noise.json'}, figure: {out / 'noise.png'}")
    if args.update_docs:
        update_docs(data, out)
        print("docs/noise.md updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
