"""`run_experiment --all`: every scenario x gains, one summary table (Markdown and JSON).

With --update-docs it also rewrites docs/results.md's generated block and copies its key
figures to docs/figures/, so the docs show what this command measured.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ehgo_control import scenarios
from ehgo_control.analysis.loop_figures import figures as loop_figures
from ehgo_control.analysis.report import markdown_table, summary_row
from ehgo_control.control.baselines import DEFAULT_PID, PidController
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.controllers import compared, display_name, verdict_pair
from ehgo_control.control.gains import DEFAULT_MU, JointGains
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.experiment.run.procs import ExperimentError
from ehgo_control.experiment.run.runner import RunSpec, run_one
from qarm_ros.provenance import docs_dir, generated_by, utc_stamp

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
HEADLINE_BEGIN, HEADLINE_END = "<!-- headline:begin -->", "<!-- headline:end -->"


def run_matrix(args: argparse.Namespace) -> int:
    root = (args.out or Path("runs") / f"matrix_{utc_stamp()}").resolve()
    names = getattr(args, "scenarios", None) or scenarios.available()
    rows: list[dict[str, Any]] = []
    runs: dict[str, str] = {}
    failures = 0
    combos: list[tuple[str, str, str | None]] = [
        (c, g, None) for c, g in compared() if not getattr(args, "controllers", None) or c in args.controllers]
    if getattr(args, "controller_exe", None):  # the user's controller, next to the shipped ones
        combos.append(("ehgo", "tuned", args.controller_exe))
    total = len(names) * len(combos)
    print(f"run_experiment --all: {total} runs ({len(names)} scenarios x {len(combos)} controllers), "
          f"about {total * 0.5:.0f} min here; results in {root}", flush=True)
    for name in names:
        scen = scenarios.load(name)
        for controller, gains, exe in combos:
            spec = RunSpec(scen, gains, args.duration or scen.duration_s, args.clock, args.real_time_factor,
                           None, controller=controller, progress=not args.no_progress,
                           composed=args.composed and exe is None, controller_exe=exe,
                           name=getattr(args, "controller_name", None))
            label = f"{name}_{spec.label}_{'own' if exe else gains}"
            spec.out = root / label
            print(f"[{len(rows) + failures + 1}/{total}] {label}", flush=True)
            try:
                folder, metrics = run_one(spec)
            except ExperimentError as exc:
                print(f"  failed: {exc}", file=sys.stderr)
                failures += 1
                continue
            if not metrics["recording_complete"]:
                print(f"  incomplete recording (lost {metrics['lost_messages']}): its claims read INCOMPLETE",
                      file=sys.stderr)
                failures += 1
            rows.append(summary_row(metrics))
            runs[label] = str(folder)
    add_ratios(rows)
    loop = loop_table()
    table = markdown_table(rows) + "\n\nBandwidth and noise sensitivity of each feedback design (shoulder joint's " \
        "nominal model; see ehgo_control/analysis/loop_figures.py):\n\n" + markdown_table(loop)
    (root / "summary.md").write_text(table + "\n")
    (root / "summary.json").write_text(json.dumps({"rows": rows, "runs": runs}, indent=2))
    print(table)
    print(f"summary: {root / 'summary.md'} and {root / 'summary.json'}")
    if getattr(args, "update_docs", False):
        update_docs(root, table, runs, rows)
    return 1 if failures else 0


def main_pair(rows: list[dict[str, Any]]) -> tuple[str, str]:
    """The (controller, gains) the verdicts set against the PID with the same gains (controllers.verdict_pair):
    config/robust.yaml's variant where it and its PID ran, else the hand-tuned EHGO."""
    return verdict_pair({(r["controller"], r["gains"]) for r in rows}) or ("ehgo", "tuned")


def add_ratios(rows: list[dict[str, Any]]) -> None:
    """Each row's max tool error over the main variant's (main_pair) in the same scenario."""
    c, g = main_pair(rows)
    base = {r["scenario"]: r["ee_err_max_mm"] for r in rows if r["controller"] == c and r["gains"] == g}
    for r in rows:
        b = base.get(r["scenario"])
        r["ee_ratio_vs_main"] = r["ee_err_max_mm"] / b if b else None


def loop_table() -> list[dict[str, Any]]:
    mu = DEFAULT_MU[1]
    designs = {
        "ehgo tuned (alpha 30, eps 1/150)": lambda: EhgoController(
            [JointGains(30, 30, 1 / 150, 3, 3, 1, mu, 1e9)], hold="foh"),
        "ehgo paper (joint 2)": lambda: EhgoController([JointGains(1.5, 3, 0.075, 15, 3, 15, mu, 1e9)], hold="foh"),
        "pid tuned": lambda: PidController([replace(DEFAULT_PID, mu=mu, saturation=1e9)]),
    }
    return [{"design": name, **loop_figures(make, mu)} for name, make in designs.items()]


def verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """One line per scenario: the main variant against the PID with its gains (error and effort), then the
    other designs."""
    c, g = main_pair(rows)
    name = display_name(c)
    by: dict[str, dict[str, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["scenario"], {})[f"{r['controller']}/{r['gains']}"] = r
    others = [("ehgo/ehgo_robust", "the tuner's EHGO"), ("ehgo/tuned", "hand-tuned EHGO"),
              ("pid/tuned", "hand-tuned PID"), ("no_sigma/tuned", "no sigma_hat"), ("position/tuned", "position mode"),
              ("computed_torque/tuned", "oracle"), ("ehgo/paper", "paper's gains")]
    out = []
    for scen, runs in by.items():
        main = runs.get(f"{c}/{g}")
        if main is None:
            continue
        e = main["ee_err_max_mm"]
        parts = [f"{name} {e:.2f} mm{_effort(main)}"]
        pid_row = runs.get(f"pid/{g}")
        if pid_row is not None:
            pid = pid_row["ee_err_max_mm"]
            who = name if e < pid else "PID"
            parts.append(f"PID {pid:.2f} mm{_effort(pid_row)} ({who} more accurate, "
                         f"x{max(e, pid) / max(min(e, pid), 1e-12):.1f}{_effort_ratio(name, main, pid_row)})")
        for key, other in others:
            if key in runs and key != f"{c}/{g}" and key != f"pid/{g}":
                parts.append(f"{other} {runs[key]['ee_err_max_mm']:.2f} mm")
        out.append(f"- {scen}: " + ", ".join(parts))
    return out


def _effort(row: dict[str, Any]) -> str:
    tv = row.get("u_tv_per_s")
    return f" at TV(u) {tv:.0f}/s" if tv is not None else ""


def _effort_ratio(name: str, main: dict[str, Any], pid: dict[str, Any]) -> str:
    a, b = main.get("u_tv_per_s"), pid.get("u_tv_per_s")
    if not a or not b:
        return ""
    return f"; the {name}'s u varies x{a / b:.1f} as much" if a >= b else f"; the PID's u varies x{b / a:.1f} as much"


def headline(rows: list[dict[str, Any]]) -> str:
    """The front page's summary of the matrix: the paper's two experiments with the main variant, against
    the PID with its gains, and the paper's gains."""
    c, g = main_pair(rows)
    name = display_name(c)
    by = {(r["scenario"], r["controller"], r["gains"]): r for r in rows}
    dist, nom = by.get(("disturbance", c, g)), by.get(("nominal", c, g))
    lines = []
    if dist and nom:
        lines.append(f"- Paper III-B, disturbance on joints 1-3, eq. 11 on the {name}: every joint within "
                     f"{dist['joint_err_max_rad'] * 1000:.1f} mrad, the tool within {dist['ee_err_max_mm']:.2f} mm "
                     f"(the paper, on hardware: < 0.01 rad and < 10 mm). Without disturbance: "
                     f"{nom['ee_err_max_mm']:.2f} mm (< 3 mm). Gains: {GAIN_SETS[g]}.")
    pairs = [(by[k], p) for k in by if k[1:] == (c, g) and (p := by.get((k[0], "pid", g))) is not None]
    if pairs:
        wins = [p["ee_err_max_mm"] / e["ee_err_max_mm"] for e, p in pairs if e["ee_err_max_mm"] < p["ee_err_max_mm"]]
        losses = [(e, p) for e, p in pairs if e["ee_err_max_mm"] >= p["ee_err_max_mm"]]
        calmer = [e for e, p in pairs if (e.get("u_tv_per_s") or 0.0) <= (p.get("u_tv_per_s") or 0.0)]
        text = (f"- Against {PID_DESIGN[g]}: a smaller tool error in {len(wins)} of {len(pairs)} scenarios")
        if wins:
            text += f" (x{min(wins):.1f} to x{max(wins):.1f})"
        if losses:
            text += "; the PID wins in " + ", ".join(
                f"{e['scenario']} ({p['ee_err_max_mm']:.1f} against {e['ee_err_max_mm']:.1f} mm)" for e, p in losses)
        if all(e.get("u_tv_per_s") is not None for e, _p in pairs):
            text += f"; u varies no more than the PID's in {len(calmer)} of {len(pairs)}"
        lines.append(text + ".")
    paper = [r["ee_err_max_mm"] for r in rows if r["controller"] == "ehgo" and r["gains"] == "paper"]
    if paper:
        lines.append(f"- The paper's own gains give {min(paper):.0f}-{max(paper):.0f} mm on the twin; "
                     "[docs/design.md](docs/design.md) explains why.")
    return "\n".join(lines)


GAIN_SETS = {"robust": "config/robust.yaml (from scripts/tune)", "tuned": "config/ehgo_tuned.yaml (hand-tuned)"}
PID_DESIGN = {"robust": "a PID tuned the same way and as informed, at matched effort",
              "tuned": "a PID with the same bandwidth and noise sensitivity"}


def update_docs(root: Path, table: str, runs: dict[str, str], rows: list[dict[str, Any]],
                docs: Path | None = None) -> None:
    docs = docs or docs_dir()
    figures = docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    c, g = main_pair(rows)
    picks = {f"disturbance_{c}_{g}": ("fig3_path", "fig5_estimates", "fig6_xy", "fig8_control"),
             f"nominal_{c}_{g}": ("fig4_joints",), "disturbance_ehgo_paper": ("fig3_path", "fig4_joints")}
    lines = ["", f"{generated_by('./scripts/run_experiment --all --update-docs')}.", "", table, "",
             f"Verdict per scenario (max tool error after the transient, and TV(u), the total variation of u "
             f"per second; the {display_name(c)} and the PID with {GAIN_SETS[g]}):", "", *verdicts(rows), ""]
    for label, figs in picks.items():
        if label not in runs:
            continue
        for fig in figs:
            src = Path(runs[label]) / "figures" / f"{fig}.png"
            if src.is_file():
                dst = figures / f"{label}_{fig}.png"
                shutil.copyfile(src, dst)
                lines.append(f"![{label} {fig}](figures/{dst.name})")
    page = docs / "results.md"
    replace_block(page, BEGIN, END, "\n".join(lines) + "\n")
    replace_block(docs.parent / "README.md", HEADLINE_BEGIN, HEADLINE_END, headline(rows))
    print(f"results updated ({page}, and the README's headline)")
