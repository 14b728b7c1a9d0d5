"""`run_experiment --all`: every scenario x gains, one summary table (Markdown and JSON).

With --update-readme it also rewrites the README's results section and copies its key
figures to docs/figures/, so the README shows what this command measured.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import sys
from pathlib import Path
from typing import Any

from ehgo_control.experiment import scenarios
from ehgo_control.experiment.analyze import markdown_table, summary_row
from ehgo_control.experiment.runner import ExperimentError, RunSpec, run_one

REPO = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
# (controller, gains): the EHGO with both gain sets, then the baselines on the tuned mu and S.
RUNS = (("ehgo", "tuned"), ("ehgo", "paper"), ("no_sigma", "tuned"), ("pid", "tuned"),
        ("computed_torque", "tuned"), ("position", "tuned"))


def run_matrix(args: argparse.Namespace) -> int:
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    root = (args.out or Path("runs") / f"matrix_{stamp}").resolve()
    names = getattr(args, "scenarios", None) or scenarios.available()
    rows: list[dict[str, Any]] = []
    runs: dict[str, str] = {}
    failures = 0
    combos = [c for c in RUNS if not getattr(args, "controllers", None) or c[0] in args.controllers]
    total = len(names) * len(combos)
    print(f"run_experiment --all: {total} runs ({len(names)} scenarios x {len(combos)} controllers), "
          f"about {total * 0.5:.0f} min here; results in {root}", flush=True)
    for name in names:
        scen = scenarios.load(name)
        for controller, gains in combos:
            label = f"{name}_{controller}_{gains}"
            print(f"[{len(rows) + failures + 1}/{total}] {label}", flush=True)
            spec = RunSpec(scen, gains, args.duration or scen.duration_s, args.clock, args.real_time_factor,
                           root / label, controller=controller, progress=not args.no_progress,
                           composed=args.composed)
            try:
                folder, metrics = run_one(spec)
            except ExperimentError as exc:
                print(f"  failed: {exc}", file=sys.stderr)
                failures += 1
                continue
            rows.append(summary_row(metrics))
            runs[label] = str(folder)
    add_ratios(rows)
    loop = loop_table()
    table = markdown_table(rows) + "\n\nBandwidth and noise sensitivity of each feedback design (shoulder joint's " \
        "nominal model; see ehgo_control/experiment/loop_figures.py):\n\n" + markdown_table(loop)
    (root / "summary.md").write_text(table + "\n")
    (root / "summary.json").write_text(json.dumps({"rows": rows, "runs": runs}, indent=2))
    print(table)
    print(f"summary: {root / 'summary.md'} and {root / 'summary.json'}")
    if getattr(args, "update_readme", False):
        update_readme(root, table, runs, rows)
    return 1 if failures else 0


def add_ratios(rows: list[dict[str, Any]]) -> None:
    """Each row's max tool error over the EHGO's (tuned) in the same scenario."""
    base = {r["scenario"]: r["ee_err_max_mm"] for r in rows if r["controller"] == "ehgo" and r["gains"] == "tuned"}
    for r in rows:
        b = base.get(r["scenario"])
        r["ee_ratio_vs_ehgo"] = r["ee_err_max_mm"] / b if b else None


def loop_table() -> list[dict[str, Any]]:
    from ehgo_control.baselines import PidController, PidGains
    from ehgo_control.controller import EhgoController
    from ehgo_control.experiment.loop_figures import figures
    from ehgo_control.gains import JointGains
    from ehgo_control.ros_params import DEFAULT_MU, default_pid_params

    mu = DEFAULT_MU[1]
    pid = {k.split(".")[1]: v for k, (v, _d) in default_pid_params().items() if k.startswith("shoulder_joint.")}
    designs = {
        "ehgo tuned (alpha 30, eps 1/150)": lambda: EhgoController(
            [JointGains(30, 30, 1 / 150, 3, 3, 1, mu, 1e9)], hold="foh"),
        "ehgo paper (joint 2)": lambda: EhgoController([JointGains(1.5, 3, 0.075, 15, 3, 15, mu, 1e9)], hold="foh"),
        "pid tuned": lambda: PidController([PidGains(pid["pid_kp"], pid["pid_ki"], pid["pid_kd"],
                                                     pid["pid_filter_rad_s"], mu, 1e9)]),
    }
    return [{"design": name, **figures(make, mu)} for name, make in designs.items()]


def verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """One line per scenario: the EHGO against the PID, its law without sigma_hat, and the oracle."""
    by: dict[str, dict[str, float]] = {}
    for r in rows:
        by.setdefault(r["scenario"], {})[f"{r['controller']}/{r['gains']}"] = r["ee_err_max_mm"]
    out = []
    for scen, errs in by.items():
        e = errs.get("ehgo/tuned")
        if e is None:
            continue
        parts = [f"EHGO {e:.2f} mm"]
        pid = errs.get("pid/tuned")
        if pid is not None:
            who = "EHGO" if e < pid else "PID"
            parts.append(f"PID {pid:.2f} mm ({who} better, x{max(e, pid) / max(min(e, pid), 1e-12):.1f})")
        for key, name in (("no_sigma/tuned", "no sigma_hat"), ("position/tuned", "position mode"),
                          ("computed_torque/tuned", "oracle"), ("ehgo/paper", "paper's gains")):
            if key in errs:
                parts.append(f"{name} {errs[key]:.2f} mm")
        out.append(f"- {scen}: " + ", ".join(parts))
    return out


def update_readme(root: Path, table: str, runs: dict[str, str], rows: list[dict[str, Any]]) -> None:
    figures = REPO / "docs" / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    picks = {"disturbance_ehgo_tuned": ("fig3_path", "fig5_estimates", "fig6_xy", "fig8_control"),
             "nominal_ehgo_tuned": ("fig4_joints",), "disturbance_ehgo_paper": ("fig3_path", "fig4_joints")}
    lines = [BEGIN, "", f"Generated by `./scripts/run_experiment --all --update-readme` ({root.name}).", "", table, "",
             "Verdict per scenario (max tool error after the transient; the PID has the EHGO's bandwidth "
             "and noise sensitivity):", "", *verdicts(rows), ""]
    for label, figs in picks.items():
        if label not in runs:
            continue
        for fig in figs:
            src = Path(runs[label]) / "figures" / f"{fig}.png"
            if src.is_file():
                dst = figures / f"{label}_{fig}.png"
                shutil.copyfile(src, dst)
                lines.append(f"![{label} {fig}](docs/figures/{dst.name})")
    lines += ["", END]
    readme = REPO / "README.md"
    text = readme.read_text()
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        _old, tail = rest.split(END, 1)
        readme.write_text(head + "\n".join(lines) + tail)
        print(f"README results section updated ({readme})")
