"""`scripts/tune`: Optuna picks gains for every training scenario at once (two objectives, batch mode).

    ./scripts/tune --controller ehgo --trials 150      # a study: runs/tuning/ehgo_robust.db
    ./scripts/tune --controller pid --trials 150       # the PID, same objectives, scenarios, budget
    ./scripts/tune --compare --write config/ehgo_robust.yaml --update-docs

A study minimises (worst-case tool error, worst-case total variation of u) over the
scenarios of config/tuning/train.yaml (see experiment/tuning.py), so its result is a Pareto
front. Studies live in an Optuna RDB storage, SQLite by default: resumable, readable by
`optuna-dashboard sqlite:///runs/tuning/ehgo_robust.db`, and shareable by several tune
processes on one or many machines (same --storage; give each its own --seed). Each run
writes the study's best-compromise gains as a params file usable with `--gains FILE`, and
draws its front. --compare sets the two fronts side by side and the errors per scenario, at
matched effort (--match worst, every) or of each family's most accurate trial (accurate).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
import yaml

from ehgo_control.control.controllers import FAMILY_NAMES, load_factory
from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.experiment.reports.fronts_figure import draw_fronts
from ehgo_control.experiment.studies import tuning
from ehgo_control.experiment.studies.cluster import dask_client
from qarm_ros.files import config_dir
from qarm_ros.provenance import docs_dir, generated_by

BEGIN, END = "<!-- tuning:begin -->", "<!-- tuning:end -->"
NAMES = {**FAMILY_NAMES, "tone": "Kalman filter with an internal model"}  # what --compare sets beside a PID
NODE = "/**/ehgo_controller"
CONSTRAINTS = ("error", "tv")  # tuning.against's two, as Optuna trial constraints (TPE favours the feasible)


def storage_url(study: str, storage: str | None) -> str:
    if storage:
        return storage
    folder = Path("runs") / "tuning"
    folder.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{folder / study}.db"


def feasible(trial: optuna.trial.FrozenTrial) -> bool:
    """Within its constraints against the opponent, if it has any (Optuna: all <= 0)."""
    return all(v <= 0.0 for v in trial.constraints.values())


def open_study(name: str, url: str, seed: int) -> optuna.Study:
    """Create or join the study. Workers started together would race to create an SQLite
    storage's tables (seen: "table trials already exists", a UNIQUE constraint on
    alembic_version): creating is serialised by a lock file beside the database."""
    import fcntl

    def create() -> optuna.Study:
        return optuna.create_study(study_name=name, storage=url, directions=["minimize", "minimize"],
                                   load_if_exists=True, sampler=optuna.samplers.TPESampler(seed=seed))

    if not url.startswith("sqlite:///"):
        return create()
    lock = Path(url[len("sqlite:///"):] + ".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "w") as f:  # closing it releases the lock
        fcntl.flock(f, fcntl.LOCK_EX)
        return create()


def objective(controller: str, base: dict[str, Any], train: tuning.TrainingSet, client: Any = None,
              space: dict[str, tuple[float, float]] | None = None,
              opponent: dict[str, dict[str, float]] | None = None) -> Any:
    """Optuna's objective: the worst-case error and TV(u); with an `opponent`'s scores per scenario, the
    trial also records its constraints against them (tuning.against)."""
    space = space or tuning.SPACES[controller]

    def run(trial: optuna.Trial) -> tuple[float, float]:
        params = {name: trial.suggest_float(name, lo, hi, log=True) for name, (lo, hi) in space.items()}
        result = tuning.evaluate(controller, tuning.gain_values(controller, params, base), train, client)
        trial.set_user_attr("per_scenario", result["per_scenario"])
        if opponent is not None:
            bad = not math.isfinite(result["worst_error_mm"])
            limits = [math.inf] * 2 if bad else tuning.against(result["per_scenario"], opponent)
            for key, limit in zip(CONSTRAINTS, limits, strict=True):
                trial.set_constraint(key, limit)
        return result["worst_error_mm"], result["worst_tv_per_s"]
    return run


def run_study(args: argparse.Namespace) -> int:
    train = tuning.load_training(args.train or config_dir() / "tuning" / "train.yaml")
    own = args.controller_class is not None
    if own != (args.space is not None):
        raise tuning.TrainingError("a controller of your own needs both --controller-class and --space")
    controller = "own" if own else args.controller
    study_name = args.study or ("own_robust" if own else f"{args.controller}_robust")
    if own:
        load_factory(args.controller_class)
        base: dict[str, Any] = {"factory": args.controller_class}
        space = tuning.load_space(args.space)
    else:
        base, space = controller_values(args.base), tuning.SPACES[args.controller]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    opponent, against = opponent_scores(args.against, args.storage, train.names) if args.against else (None, None)
    url = storage_url(study_name, args.storage)
    study = open_study(study_name, url, args.seed)
    for key, value in (("controller", controller), ("base", args.controller_class or args.base),
                       ("train", train.source), ("scenarios", train.names), ("duration_s", train.duration_s),
                       ("against", against)):
        if key not in study.user_attrs:
            study.set_user_attr(key, value)
    for key, value in (("controller", controller), ("against", against)):
        if study.user_attrs.get(key) != value:
            raise tuning.TrainingError(f"study {study_name} has {key} {study.user_attrs.get(key)}, not {value}")
    before = len(study.trials)
    print(f"tune: study {study_name} ({controller}, {before} trials so far), {args.trials} more trials"
          + (f" or {args.timeout:g} s" if args.timeout else "") + f", {len(train.names)} scenarios x "
          f"{train.duration_s:g} s each; storage {url}", flush=True)
    for start in args.start or []:  # first in the queue; a point the study has already tried is skipped
        study.enqueue_trial(tuning.start_params(controller, controller_values(start)), skip_if_exists=True)
    with dask_client(args.workers, args.scheduler) as client:
        study.optimize(objective(controller, base, train, client, space, opponent), n_trials=args.trials,
                       timeout=args.timeout, show_progress_bar=not args.no_progress)
    pick = (front := front_of(study))["compromise"]
    out = Path(args.out or Path("runs") / "tuning" / f"{study_name}_best.yaml")
    if own:  # its factory's keywords, for the user's own node or batch runs
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(yaml.safe_dump({"factory": args.controller_class, "params": pick.params,
                                       "worst_error_mm": pick.values[0], "worst_tv_per_s": pick.values[1]}))
    else:
        write_gains(out, {args.controller: (study, pick)}, base_file=args.base)
    figure = out.with_name(f"{study_name}_front.png")
    draw_fronts({controller: front}, figure)
    print(f"tune: {len(study.trials) - before} trials run; front of {len(front['trials'])} points")
    print(f"best compromise: trial {pick.number}, worst tool error {pick.values[0]:.2f} mm, worst TV(u) "
          f"{pick.values[1]:.0f}/s; gains: {out} (use with --gains {out}); front: {figure}")
    return 0


def opponent_scores(name: str, storage: str | None, names: Sequence[str]) -> tuple[dict[str, Any], list[Any]]:
    """The per-scenario scores of study `name`'s best compromise, which must have the same training
    scenarios; and [name, trial number], stored with the study tuned against it."""
    try:
        study = optuna.load_study(study_name=name, storage=(url := storage_url(name, storage)))
    except KeyError:
        raise tuning.TrainingError(f"--against {name}: no such study in {url}") from None
    if list(study.user_attrs.get("scenarios", [])) != list(names):
        raise tuning.TrainingError(f"--against {name}: its training scenarios are not this study's")
    pick = front_of(study)["compromise"]
    return pick.user_attrs["per_scenario"], [name, pick.number]


def front_of(study: optuna.Study) -> dict[str, Any]:
    """Every finished trial, the front and its best compromise: of the feasible trials when there are any."""
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE
            and all(math.isfinite(v) for v in t.values)]
    if not done:
        raise tuning.TrainingError(f"study {study.study_name} has no finished trial")
    points = [(t.values[0], t.values[1]) for t in done]
    idx = tuning.pareto(points)
    ok = [i for i in range(len(done)) if feasible(done[i])] or list(range(len(done)))
    sub = [points[i] for i in ok]
    return {"all": done, "trials": [done[i] for i in idx], "points": points, "front": idx,
            "compromise": done[ok[tuning.best_compromise(sub, tuning.pareto(sub))]]}


def write_gains(path: Path, picks: dict[str, tuple[optuna.Study, Any]], base_file: str = "tuned",
                informed: dict[str, Any] | None = None) -> None:
    """A params file: the base gain set with each tuned controller's gains from its picked trial, what the
    PID was tuned knowing (`informed`: its base's pid_use_speed, pid_nominal, nominal_model), and the `mode`
    of the first pick (the variant the file selects; the PID's gains beside it serve --controller pid)."""
    values = controller_values(base_file)
    values.update({k: v for k, v in (informed or {}).items() if k in tuning.INFORMED})
    header = ["# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at",
              "# once: objectives, the worst case over the scenarios of the max tool error and of the total",
              f"# variation of u per second. Base: {base_file}; the wrist keeps the base's gains.",
              f"# Written {dt.datetime.now(dt.timezone.utc).isoformat(timespec='seconds')}."]
    for controller, (study, trial) in picks.items():
        values = tuning.gain_values(controller, trial.params, values)
        header.append(f"# {controller}: study {study.study_name}, {len(study.trials)} trials, trial {trial.number}: "
                      f"worst tool error {trial.values[0]:.2f} mm, worst TV(u) {trial.values[1]:.0f}/s over "
                      f"{', '.join(study.user_attrs.get('scenarios', []))}")
        header.append(f"#   {controller} params: " + ", ".join(f"{k} {v:.4g}" for k, v in trial.params.items()))
    values["mode"] = tuning.MODES.get(first := next(iter(picks)), first)
    params = {k: (round(v, 10) if isinstance(v, float) else v) for k, v in values.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(header) + "\n" + yaml.safe_dump({NODE: {"ros__parameters": params}},
                                                               sort_keys=False))


def compare(args: argparse.Namespace) -> int:
    """The fronts of an EHGO-family study (ehgo, cascade, model, kalman) and of a PID study; the former at
    the PID's effort, per scenario."""
    studies = {}
    for name in args.studies:
        study = optuna.load_study(study_name=name, storage=storage_url(name, args.storage))
        studies[study.user_attrs["controller"]] = study
    family = [c for c in studies if c != "pid"]
    if "pid" not in studies or len(family) != 1 or family[0] not in NAMES:
        raise tuning.TrainingError(f"--compare needs one study of {sorted(NAMES)} and one pid study, "
                                   f"got {sorted(studies)}")
    observer = family[0]
    studies = {"ehgo": studies[observer], "pid": studies["pid"]}  # the family's study under the EHGO's key
    fronts = {c: front_of(s) for c, s in studies.items()}
    pid = fronts["pid"]["compromise"]
    e, against = fronts["ehgo"], studies["ehgo"].user_attrs.get("against")
    if args.match == "accurate":  # each family's most accurate trial, no effort matched
        pid, idx = min(fronts["pid"]["all"], key=lambda t: t.values[0]), min(e["front"], key=lambda i: e["points"][i])
    elif args.match == "every":  # of a study tuned against this PID's pick, only its feasible trials
        if against and against != [studies["pid"].study_name, pid.number]:
            raise tuning.TrainingError(f"study {studies['ehgo'].study_name} was tuned against {against}, not this PID")
        pool = [t for t in e["all"] if feasible(t)]
        k = tuning.at_effort_everywhere([t.values[0] for t in pool], [tv_by_scenario(t) for t in pool],
                                        tv_by_scenario(pid))
        idx = None if k is None else e["all"].index(pool[k])
    else:
        idx = tuning.at_effort(e["points"], e["front"], pid.values[1])
    ehgo = e["all"][idx] if idx is not None else e["all"][min(e["front"], key=lambda i: e["points"][i][1])]
    miss = None
    if idx is None and args.match == "every" and against:  # none within: the nearest miss, and by how much
        ehgo = min(e["all"], key=lambda t: sum(max(v, 0.0) for v in t.constraints.values()))
        miss = (f"No {NAMES[observer]} trial is at or below the PID's tool error at no more TV(u) in every scenario "
                f"(it was tuned against it); the nearest (trial {ehgo.number}) is shown: at worst "
                f"{1 + ehgo.constraints['error']:.2f}x the PID's error and "
                f"{1 + ehgo.constraints['tv']:.2f}x its TV(u).")
    matched = idx is not None and args.match != "accurate"
    rows = verdict_rows(ehgo, pid)
    text = verdict_text(studies, ehgo, pid, rows, matched, NAMES[observer], args.match, miss)
    print(text)
    out = Path(args.out or Path("runs") / "tuning")
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "fronts.png"
    draw_fronts({observer: fronts["ehgo"], "pid": fronts["pid"]}, figure, {observer: ehgo, "pid": pid})
    (out / "verdict.json").write_text(json.dumps({"rows": rows, "matched_effort": matched,
                                                  "ehgo_trial": ehgo.number, "pid_trial": pid.number}, indent=1))
    print(f"fronts: {figure}")
    if args.write:
        bases = [controller_values(str(studies[c].user_attrs.get("base", "tuned"))) for c in ("ehgo", "pid")]
        write_gains(Path(args.write), {observer: (studies["ehgo"], ehgo), "pid": (studies["pid"], pid)},
                    informed=tuning.informed_values(*bases))
        print(f"gains written: {args.write} (--gains {args.write}; both controllers)")
    if args.update_docs:
        docs = docs_dir()
        (docs / "figures").mkdir(parents=True, exist_ok=True)
        tag = f"_{args.block}" if args.block else "" if observer == "ehgo" else f"_{observer}"  # or its variant's
        (docs / "figures" / f"tuning_fronts{tag}.png").write_bytes(figure.read_bytes())
        begin, end = (BEGIN, END) if not tag else (f"<!-- tuning{tag}:begin -->", f"<!-- tuning{tag}:end -->")
        replace_block(docs / "tuning.md", begin, end,
                      f"\n{text}\n\n![the two fronts](figures/tuning_fronts{tag}.png)\n")
        print("docs/tuning.md updated")
    return 0


def tv_by_scenario(trial: Any) -> dict[str, float]:
    """A trial's TV(u) per training scenario (1/s)."""
    return {s: float(m["u_tv_per_s"]) for s, m in trial.user_attrs["per_scenario"].items()}


def verdict_rows(ehgo: Any, pid: Any) -> list[dict[str, Any]]:
    e, p = ehgo.user_attrs["per_scenario"], pid.user_attrs["per_scenario"]
    return [{"scenario": s, "ehgo_mm": e[s]["ee_error_max_mm"], "pid_mm": p[s]["ee_error_max_mm"],
             "ehgo_tv": e[s]["u_tv_per_s"], "pid_tv": p[s]["u_tv_per_s"]} for s in e]


def verdict_text(studies: dict[str, optuna.Study], ehgo: Any, pid: Any, rows: Sequence[dict[str, Any]],
                 matched: bool, name: str = "EHGO", match: str = "worst", miss: str | None = None) -> str:
    behind, calmer = tuning.head_to_head([(r["ehgo_mm"], r["pid_mm"], r["ehgo_tv"], r["pid_tv"]) for r in rows])
    wins = len(rows) - len(behind)
    head = [f"{generated_by('./scripts/tune --compare')} from studies {studies['ehgo'].study_name} "
            f"({len(studies['ehgo'].trials)} trials) and {studies['pid'].study_name} "
            f"({len(studies['pid'].trials)} trials).", "",
            f"Each family's most accurate trial, no effort matched: the {name}'s trial {ehgo.number} (worst-case "
            f"TV(u) {ehgo.values[1]:.0f}/s), the PID's trial {pid.number} ({pid.values[1]:.0f}/s)."
            if match == "accurate" else
            f"The PID's best compromise (trial {pid.number}) sets the effort: worst-case TV(u) "
            f"{pid.values[1]:.0f}/s" + (" and its TV(u) in each scenario. " if match == "every" else ". ") + (
                f"The {name}'s most accurate trial with a TV(u) no higher than the PID's in every scenario is trial "
                f"{ehgo.number} (worst-case TV(u) {ehgo.values[1]:.0f}/s)." if matched and match == "every" else
                f"The {name}'s most accurate front point within that effort is trial {ehgo.number} "
                f"(worst-case TV(u) {ehgo.values[1]:.0f}/s)." if matched else miss if miss else
                f"No {name} front point is that calm; the calmest (trial {ehgo.number}, {ehgo.values[1]:.0f}/s) "
                "is shown."), "",
            f"| scenario | {name} tool error (mm) | PID tool error (mm) | {name} TV(u) (1/s) | PID TV(u) (1/s) |",
            "|---|---|---|---|---|"]
    body = [f"| {r['scenario']} | {r['ehgo_mm']:.2f} | {r['pid_mm']:.2f} | {r['ehgo_tv']:.0f} | {r['pid_tv']:.0f} |"
            for r in rows]
    tail = ["", f"{'Each at its own effort' if match == 'accurate' else 'At matched effort'} the {name}'s tool "
            f"error is at or below the PID's in {wins} of {len(rows)} "
            f"scenarios, with a total variation of u no higher in {calmer} of {len(rows)}."]
    best = {c: min((t for t in s.trials if t.values), key=lambda t: t.values[0]) for c, s in studies.items()}
    tail.append("Where each family stops (the most accurate point of each front): " + "; ".join(
        f"{c.upper() if c == 'pid' else name} {t.values[0]:.2f} mm worst case at TV(u) {t.values[1]:.0f}/s "
        f"(trial {t.number})" for c, t in best.items()) + ".")
    return "\n".join(head + body + tail)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tune", description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=sorted(tuning.SPACES), default="ehgo")
    ap.add_argument("--trials", type=int, default=100, help="trials to add to the study (default 100)")
    ap.add_argument("--timeout", type=float, default=None, help="stop adding trials after this many seconds")
    ap.add_argument("--seed", type=int, default=1, help="the sampler's seed (one per process sharing a study)")
    ap.add_argument("--study", default=None, help="study name (default <controller>_robust)")
    ap.add_argument("--storage", default=None,
                    help="Optuna storage URL (default sqlite:///runs/tuning/<study>.db)")
    ap.add_argument("--train", type=Path, default=None, help="training set (default config/tuning/train.yaml)")
    ap.add_argument("--controller-class", default=None, metavar="MODULE:NAME",
                    help="tune your own controller (batch protocol): its factory, called with the trial's keywords")
    ap.add_argument("--space", type=Path, default=None,
                    help="with --controller-class: YAML of keyword -> [low, high] (log-uniform)")
    ap.add_argument("--against", default=None, metavar="STUDY", help="constrain the trials to at or below this "
                    "study's best compromise in tool error and TV(u) in every training scenario (tuning.against)")
    ap.add_argument("--start", nargs="+", default=None, metavar="GAINS", help="kalman, tone: gain sets the "
                    "study tries first (tuning.start_params)")
    ap.add_argument("--base", default="tuned", help="gain set the tuned gains replace (default tuned)")
    ap.add_argument("--out", default=None, help="gains file to write (default runs/tuning/<study>_best.yaml); "
                                                "with --compare, the folder of the figure")
    ap.add_argument("--workers", type=int, default=0, help="score each trial's scenarios on a LocalCluster")
    ap.add_argument("--scheduler", default=None, help="score each trial's scenarios on this Dask scheduler")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--compare", action="store_true", help="compare the ehgo and pid studies (--studies)")
    ap.add_argument("--studies", nargs=2, default=["ehgo_robust", "pid_robust"], metavar="STUDY")
    ap.add_argument("--match", choices=("worst", "every", "accurate"), default="worst", help="with --compare: the "
                    "family's pick at the PID's worst-case TV(u) (worst, default), at no more TV(u) than the PID's in "
                    "every scenario (every), or each family's most accurate trial at its own effort (accurate)")
    ap.add_argument("--write", default=None, help="with --compare: write both picks into this gains file")
    ap.add_argument("--update-docs", action="store_true", help="with --compare: rewrite docs/tuning.md's block")
    ap.add_argument("--block", default=None, metavar="TAG",
                    help="with --update-docs: the block tuning_TAG and figure tuning_fronts_TAG.png (default: the "
                         "variant's own, none for the EHGO)")
    args = ap.parse_args(argv)
    try:
        if args.trials < 1 or (args.timeout is not None and args.timeout <= 0):
            raise tuning.TrainingError("--trials must be >= 1 and --timeout > 0")
        return compare(args) if args.compare else run_study(args)
    except (tuning.TrainingError, optuna.exceptions.OptunaError, KeyError, ValueError) as exc:
        print(f"tune: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
