"""`scripts/run_experiment`: the command line of the experiments.

One run (`runner.run_one`), every scenario x controller (`--all`, `matrix.run_matrix`)
or Theorem 1's recovery sweep (`--recovery`, `recovery.main`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ehgo_control import scenarios
from ehgo_control.analysis import figure_pool
from ehgo_control.analysis.report import claims_table
from ehgo_control.experiment.run.procs import ExperimentError
from ehgo_control.experiment.run.runner import ARMS, CONTROLLERS, RunSpec, run_one, selected_controller
from ehgo_control.recording.mcap_files import RunReadError
from ehgo_control.scenarios import ScenarioError
from ehgo_control.viewing.video_options import VideoError, add_video_options, video_options
from qarm_ros.interface import LOOP_QOS
from qarm_ros.launch import exit_process

INCOMPLETE = 3  # exit code of a run whose recording lacks messages: its claims are not judged


def print_result(folder: Path, metrics: dict[str, Any]) -> None:
    if not metrics["recording_complete"]:
        lost = ", ".join(f"{t}: {n}" for t, n in metrics["lost_messages"].items())
        lost = f"lost of the sim's messages: {lost}" if lost else "none of the sim's messages lost"
        tail = int(metrics.get("missing_tail_samples", 0))
        sys.stderr.write(f"warning: the recording is incomplete ({lost}; {metrics['missing_samples']} steps lack a "
                         f"command or reference{'; recovered bag' if metrics['recovered'] else ''}"
                         f"{f'; it stops {tail} periods before the end' if tail else ''}): "
                         "the claims read INCOMPLETE\n")
    print(claims_table(metrics))
    files = sorted(folder.glob("*.mcap"))
    print(f"recording: {files[0] if len(files) == 1 else folder}")
    for name, path in (("metrics", folder / "metrics.json"), ("figures", folder / "figures")):  # or why not
        print(f"note: {metrics[f'{name}_error']}" if f"{name}_error" in metrics else f"{name + ':':10} {path}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="run_experiment", description="Reproduce the paper's experiments on the twin.")
    ap.add_argument("--scenario", default="disturbance",
                    help="scenario name or YAML file (default disturbance; available: "
                    f"{', '.join(scenarios.available())})")
    ap.add_argument("--gains", default="tuned", help="paper, tuned or a params YAML file (default tuned)")
    ap.add_argument("--controller", default=None, choices=CONTROLLERS,
                    help="default: the one the gains file selects (its mode: robust.yaml's is the best EHGO-family "
                    "variant), else ehgo; ehgo, cascade (eq. 11 on the cascade ESO), model (the model-assisted EHGO on "
                    "config/nominal_model.yaml), kalman (a Kalman filter that fuses the speed reading) or a "
                    "baseline: no_sigma, pid, computed_torque (oracle), position")
    ap.add_argument("--controller-exe", default=None, metavar="COMMAND",
                    help="your own controller: the command that starts its node (e.g. \"ros2 run my_pkg my_ctl\" "
                    "or \"python my_ctl.py\"); it gets --ros-args -r __ns:=NAMESPACE appended")
    ap.add_argument("--controller-name", default=None, help="with --controller-exe: its name in tables")
    ap.add_argument("--graph-timeout", type=float, default=60.0,
                    help="wall seconds for the nodes to come up and match (default 60)")
    ap.add_argument("--duration", type=float, default=None, help="sim seconds (default: the scenario's, 16)")
    ap.add_argument("--clock", choices=("lockstep", "wall"), default=None,
                    help="lockstep (default with --arm sim) or wall (the only one with --arm hil-twin)")
    ap.add_argument("--arm", choices=ARMS, default="sim",
                    help="sim (default): the twin's node qarm_sim; hil-twin: the real arm's node qarm_hil on the twin "
                    "board, in place of the sim (on the wall clock)")
    ap.add_argument("--real-time-factor", type=float, default=1.0, help="wall clock only")
    ap.add_argument("--loop-qos", choices=LOOP_QOS, default="reliable",
                    help="QoS of the loop's streams on every node: reliable (default; lockstep needs it) or "
                    "sensor_data (BEST_EFFORT, for a wall-clock loop over a lossy link; docs/network.md)")
    ap.add_argument("--composed", action="store_true",
                    help="run sim, controller and trajectory in one process (closed_loop) instead of three")
    ap.add_argument("--namespace", default="/qarm",
                    help="the arm's namespace (default /qarm); a second arm in the same ROS_DOMAIN_ID takes "
                    "another one, with --no-clock")
    ap.add_argument("--no-clock", action="store_true",
                    help="the sim does not publish /clock (publish_clock false): one clock per domain")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/<UTC>_<scenario>_...)")
    ap.add_argument("--all", action="store_true", help="every scenario x gains, with a summary table")
    ap.add_argument("--scenarios", nargs="*", default=None, help="with --all: only these scenarios")
    ap.add_argument("--controllers", nargs="*", default=None, help="with --all: only these controllers")
    ap.add_argument("--update-docs", action="store_true", help="with --all: rewrite docs/results.md's results")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--recovery", action="store_true",
                    help="Theorem 1 (iii): sweep epsilon against the state-feedback reference (batch mode)")
    ap.add_argument("--alpha", type=float, default=10.0, help="with --recovery: alpha1 = alpha2")
    add_video_options(ap)
    args = ap.parse_args(argv)
    args.clock = args.clock or ("wall" if args.arm == "hil-twin" else "lockstep")
    try:
        video = video_options(args, progress=not args.no_progress)  # checked before the run
        if args.recovery:
            from ehgo_control.experiment.studies import recovery  # batch mode and MuJoCo: only for the sweep

            rec_args = ["--alpha", str(args.alpha), "--duration", str(args.duration or 4.0)]
            return recovery.main(rec_args + (["--out", str(args.out)] if args.out else []))
        if args.all:
            from ehgo_control.experiment.reports.matrix import run_matrix  # the controllers' cores: only for --all

            return run_matrix(args)
        scen = scenarios.load(args.scenario)
        controller = args.controller or selected_controller(args.gains)
        spec = RunSpec(scen, args.gains, args.duration or scen.duration_s, args.clock, args.real_time_factor,
                       args.out, controller=controller, progress=not args.no_progress, composed=args.composed,
                       namespace=args.namespace, publish_clock=not args.no_clock, controller_exe=args.controller_exe,
                       name=args.controller_name, graph_timeout_s=args.graph_timeout, video=video, arm=args.arm,
                       loop_qos=args.loop_qos)
        print(f"run_experiment: {scen.name} ({scen.description}), {spec.label} with {args.gains} gains, "
              f"{spec.duration:g} s, {args.clock} clock{', composed' if args.composed else ''}"
              f"{', on qarm_hil with the twin board' if args.arm == 'hil-twin' else ''}")
        folder, metrics = run_one(spec)
        print_result(folder, metrics)
        if "video_error" in metrics:
            raise VideoError(metrics["video_error"])
        if "video" in metrics:
            print(f"video:     {metrics['video']}")
        return 0 if metrics["recording_complete"] and "fault" not in metrics else INCOMPLETE
    except (ExperimentError, ScenarioError, RunReadError, VideoError) as exc:
        print(f"run_experiment: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # the run's own files (a full disk: the recorder stops before, keeping room)
        if exc.filename is None:
            raise
        print(f"run_experiment: error: {exc.filename}: {exc.strerror or exc}; what was recorded is kept",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("run_experiment: interrupted; what was recorded is kept", file=sys.stderr)
        return 130
    finally:
        figure_pool.close_shared()


if __name__ == "__main__":
    exit_process(main())  # the watcher's DDS participant: its teardown costs 0.1-0.2 s of the user's wait
