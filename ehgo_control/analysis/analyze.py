"""`scripts/analyze_run RUN [RUN ...]`: metrics.json, the paper's figures and a claims table.

With one run it writes `metrics.json` and `figures/` next to the recording and prints
what the paper claims against what the run measured. With several it also prints them
side by side and draws overlaid errors.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ehgo_control import scenarios
from ehgo_control.analysis.metrics import (
    check_claims,
    effort_metrics,
    lost_messages,
    missing_samples,
    tracking_metrics,
    true_sigma,
)
from ehgo_control.recording.bag_reader import RunData, RunReadError, load_run
from ehgo_control.ros_params import default_gain_params
from ehgo_control.viewing.video import BACKENDS, VideoError, VideoOptions, parse_size, write_video

PAPER_NOMINAL = {"joint_error_max_rad": 0.01, "ee_error_max_pct": 3.0}
PAPER_DISTURBED = {"joint_error_max_rad": 0.01, "ee_error_max_m": 0.01}


def controller_params(run: RunData) -> dict[str, Any]:
    for fqn, params in run.parameters.items():
        if fqn.endswith("/ehgo_controller") or "base_joint.mu" in params:
            return params
    return {k: v for k, (v, _d) in default_gain_params().items()}


def recorded_gains_name(params: dict[str, Any]) -> str:
    """A run's gains by the name of the config file they match (the recorder stores every node's
    parameters at start), else "recorded"."""
    import yaml

    from ehgo_control.scenarios import config_dir

    for name in ("tuned", "paper"):
        try:
            data = yaml.safe_load((config_dir() / f"ehgo_{name}.yaml").read_text())
        except OSError:
            continue
        values = data["/**/ehgo_controller"]["ros__parameters"]
        if all(k in params and float(params[k]) == float(v) for k, v in values.items()
               if isinstance(v, int | float) and not isinstance(v, bool)):
            return name
    return "recorded"


def run_sigma(run: RunData) -> np.ndarray:
    """The true sigma of every sample (eq. 3), with the recorded mu."""
    ctl = controller_params(run)
    mu = np.array([float(ctl.get(f"{j}.mu", 1.0)) for j in run.joints])
    return true_sigma(run.t, run.qdd_prev, run.u, mu, run.period_s)


def run_metrics(run: RunData, transient_s: float | None = None, sigma: np.ndarray | None = None) -> dict[str, Any]:
    info = run.run_info
    scenario_name = info.get("scenario", "manual")
    scen = None
    with contextlib.suppress(scenarios.ScenarioError):
        scen = scenarios.load(scenario_name)
    transient = transient_s if transient_s is not None else float(
        info.get("transient_s", scen.transient_s if scen else 2.0))
    span = float(run.t[-1] - run.t[0])
    if transient >= span:
        transient = 0.5 * span  # a run shorter than the transient: score its second half
    ctl = controller_params(run)
    sat = np.array([float(ctl.get(f"{j}.saturation", math.inf)) for j in run.joints])
    radius = float(run.param("trajectory", "circle_radius", 0.1))
    xi = np.array([float(v) for v in run.param("qarm_sim", "xi", [1.0] * len(run.joints))])
    sigma = run_sigma(run) if sigma is None else sigma
    t = run.t - run.t[0]
    args = (run.joints, t, run.q, run.r, run.qd, run.eta2, sigma, run.sigma_hat, run.u, run.u_raw, sat)
    after = tracking_metrics(*args, from_t=transient, radius=radius)
    whole = tracking_metrics(*args, from_t=0.0, radius=radius)
    controller = info.get("controller", "ehgo")
    effort = (None if controller == "position" else
              effort_metrics(run.joints, t, run.u, run.u_raw, sat, xi, run.period_s, transient))
    disturbed = any(bool(v) for v in run.param("qarm_sim", "disturbance_enabled", [False]))
    claims = (scen.claims if scen and scen.claims else (PAPER_DISTURBED if disturbed else PAPER_NOMINAL))
    gains_name = info.get("gains") or recorded_gains_name(ctl)
    metrics: dict[str, Any] = {
        "scenario": scenario_name,
        "gains": gains_name,
        "controller": controller,
        "gain_values": {j: {g: ctl.get(f"{j}.{g}") for g in
                            ("alpha1", "alpha2", "epsilon", "gamma1", "gamma2", "gamma3", "mu", "saturation")}
                        for j in run.joints},
        "transient_s": transient,
        **after,
        "effort": effort,
        "whole_run": whole,
        # In lockstep every step answers a command, so a step without one in the bag was lost;
        # on the wall clock the sim steps before the controller is up (counted by the sim apart).
        "missing_samples": max(missing_samples(run.t, run.period_s), run.unaligned + (
            run.unaligned_before if run.param("qarm_sim", "clock_mode", "lockstep") == "lockstep" else 0)),
        "late_commands": int(run.diagnostics.get("late_commands", 0)),
        "ticks_before_first_command": int(run.diagnostics.get("ticks_before_first_command", 0)),
        "missed_commands": int(run.diagnostics.get("missed_commands", 0)),
        "watchdog_trips": int(run.diagnostics.get("watchdog_trips", 0)),
        "duty_clipped_steps": int(run.diagnostics.get("duty_clipped_steps", 0)),
        "torque_off_steps": int(run.diagnostics.get("torque_off_steps", 0)),
        "messages": run.counts,
        "missing_topics": sorted(run.missing),
        "sim_published": {k[len("published_"):]: int(v) for k, v in run.diagnostics.items()
                          if k.startswith("published_")},
        "duration_s": span,
        "recovered": run.recovered,
        "segments": run.segments,
        "analysed_segment": ("the whole run" if run.segments == 1 else
                             f"the last of {run.segments} (the sim was reset {run.segments - 1} time(s))"),
        "parameter_changes": run.parameter_changes,
        "run_info": run.run_info,
    }
    metrics["lost_messages"] = lost_messages(metrics["sim_published"], run.counts)
    metrics["recording_complete"] = not (metrics["lost_messages"] or metrics["missing_samples"] or run.recovered)
    metrics["claims"] = check_claims(after, claims, metrics["recording_complete"])
    return metrics


def claims_table(metrics: dict[str, Any]) -> str:
    lines = [f"Paper's claims vs this run ({metrics['scenario']}, gains {metrics['gains']}, after "
             f"{metrics['transient_s']:g} s):",
             f"  {'claim':<24} {'paper':>10} {'measured':>12}  result"]
    for row in metrics["claims"]:
        verdict = "INCOMPLETE" if row["pass"] is None else "PASS" if row["pass"] else "FAIL"
        lines.append(f"  {row['claim']:<24} {'< ' + format(row['bound'], 'g'):>10} "
                     f"{row['measured']:>12.5f}  {verdict}")
    per = metrics["joint_error_max_rad"]
    lines.append("  per joint max |q - r| (rad): " + ", ".join(f"{k} {v:.5f}" for k, v in per.items()))
    lines.append(f"  tool error max {metrics['ee_error_max_m'] * 1000:.3f} mm "
                 f"({metrics['ee_error_max_pct']:.2f} % of the radius), rms {metrics['ee_error_rms_m'] * 1000:.3f} mm")
    eff = metrics.get("effort")
    if eff:
        lines.append("  effort: total variation of u per s " + ", ".join(
            f"{k} {v:.0f}" for k, v in eff["u_tv_per_s"].items()) + f"; power above 20 Hz "
            f"{100 * eff['u_power_above_20hz']['total']:.0f} %; at a limit {100 * eff['limit_fraction']['any']:.1f} %")
    if not metrics.get("recording_complete", True):
        lost = ", ".join(f"{k} {v}" for k, v in metrics.get("lost_messages", {}).items()) or "none counted"
        lines.append(f"  INCOMPLETE recording: messages lost per topic: {lost}; {metrics.get('missing_samples', 0)} "
                     f"samples missing{'; recovered from an unfinished bag' if metrics.get('recovered') else ''}")
    return "\n".join(lines)


def summary_row(m: dict[str, Any]) -> dict[str, Any]:
    return {
        "scenario": m["scenario"], "controller": m.get("controller", "ehgo"), "gains": m["gains"],
        "joint_err_max_rad": max(m["joint_error_max_rad"].values()),
        "joint_err_rms_rad": max(m["joint_error_rms_rad"].values()),
        "ee_err_max_mm": m["ee_error_max_m"] * 1000.0, "ee_err_rms_mm": m["ee_error_rms_m"] * 1000.0,
        "ee_err_max_pct": m["ee_error_max_pct"],
        "sigma_err_rms": max(v for k, v in m["sigma_estimate_error_rms"].items() if k != "wrist_joint"),
        "u_tv_per_s": eff["u_tv_per_s"]["total"] if (eff := m.get("effort")) else None,
        "u_hf_pct": 100.0 * eff["u_power_above_20hz"]["total"] if eff else None,
        "claims_pass": (all(r["pass"] for r in m["claims"]) if m.get("recording_complete", True) else "INCOMPLETE")
        if m["claims"] else None,
    }


def markdown_table(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    keys = list(rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        cells = []
        for k in keys:
            v = r[k]
            cells.append(f"{v:.4g}" if isinstance(v, float) else ("-" if v is None else str(v)))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def analyze(path: Path, figures: bool = True, quiet: bool = False, video: VideoOptions | None = None) -> dict[str, Any]:
    run = load_run(path)
    sigma = run_sigma(run)
    metrics = run_metrics(run, sigma=sigma)
    folder = path if path.is_dir() else path.parent
    if figures:
        from ehgo_control.analysis.figures import draw_all

        metrics["figures"] = draw_all(run, sigma, folder / "figures",
                                      f"{metrics['scenario']} / {metrics['gains']}")
    out = folder / "metrics.json"
    out.write_text(json.dumps(metrics, indent=2, default=str))
    metrics["metrics_path"] = str(out)
    if not quiet:
        if run.recovered:
            print(f"note: {path} was not finished (killed?); read the recovered copy in {folder / 'recovered'}")
        if run.segments > 1:
            print(f"note: the sim was reset during this run; analysed {metrics['analysed_segment']}")
        for c in run.parameter_changes:
            print(f"note: at sim time {c['sim_time']:.3f} s {c['node']} set {c['name']} = {c['value']}")
        print(claims_table(metrics))
        print(f"metrics: {out}")
    if video is not None:  # last, from the run read above: a failed video loses nothing else
        try:
            metrics["video"] = str(write_video(run, folder, video))
        except VideoError as exc:
            metrics["video_error"] = str(exc)
    return metrics


def add_video_options(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("video (MuJoCo offscreen, from ground_truth)")
    g.add_argument("--video", action="store_true", help="render RUN/video.mp4 (or --video-out)")
    g.add_argument("--video-out", type=Path, default=None, help="video file, .mp4 (H.264) or .gif")
    g.add_argument("--fps", type=float, default=30.0, help="frames per second of sim time (default 30)")
    g.add_argument("--size", default="640x480", help="WIDTHxHEIGHT, even (default 640x480)")
    g.add_argument("--from", dest="video_from", type=float, default=None, help="first sim second drawn")
    g.add_argument("--to", dest="video_to", type=float, default=None, help="last sim second drawn")
    g.add_argument("--gl", default="auto", choices=("auto", *BACKENDS), help="auto (EGL, then OSMesa), egl or osmesa")


def video_options(args: argparse.Namespace, progress: bool = True) -> VideoOptions | None:
    """The parsed video options (sizes checked now, before any work), or None without --video."""
    if not args.video:
        return None
    return VideoOptions(args.video_out, args.fps, parse_size(args.size), args.video_from, args.video_to, args.gl,
                        progress)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="analyze_run", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders or .mcap files")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="where a comparison of several runs goes")
    add_video_options(ap)
    args = ap.parse_args(argv)
    results, failed = [], 0
    try:
        video = video_options(args)
    except VideoError as exc:
        print(f"analyze_run: error: {exc}", file=sys.stderr)
        return 1
    for p in args.runs:
        try:
            metrics = analyze(p, figures=not args.no_figures, video=video)
            results.append((p, metrics))
            if "video_error" in metrics:
                raise VideoError(metrics["video_error"])
            if "video" in metrics:
                print(f"video:   {metrics['video']}")
        except (RunReadError, VideoError) as exc:
            print(f"analyze_run: error: {exc}", file=sys.stderr)
            failed += 1
    if len(results) > 1:
        rows = [summary_row(m) for _p, m in results]
        print(markdown_table(rows))
        if not args.no_figures:
            from ehgo_control.analysis.figures import draw_comparison

            out = args.out or Path(results[0][0]).parent
            runs = [(f"{m['scenario']}/{m['gains']}", load_run(p)) for p, m in results]
            print(draw_comparison(runs, out))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
