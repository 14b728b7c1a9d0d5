"""Tuning: pole placements that are Hurwitz by construction, the front, and scripts/tune on a tiny budget."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import optuna
import pytest
from conftest import REPO

from ehgo_control.control.baselines import pid_gains_from
from ehgo_control.control.controllers import make_controller
from ehgo_control.control.gain_files import controller_values
from ehgo_control.control.gains import JointGains, gains_from
from ehgo_control.experiment.reports import fronts_figure
from ehgo_control.experiment.run.runner import selected_controller
from ehgo_control.experiment.studies import tune, tuning
from qarm_ros.files import config_dir, params_file_values


@pytest.mark.parametrize("rho", [0.1, 0.5, 1.0, 2.0])
def test_the_observer_poles_are_where_the_placement_puts_them(rho):
    g1, g2, g3 = tuning.observer_gammas(rho)
    np.testing.assert_allclose([1.0, g1, g2, g3], np.poly([-1.0, -1.0, -rho]), rtol=1e-12)
    assert np.all(np.roots([1.0, g1, g2, g3]).real < 0)
    JointGains(30, 30, 0.01, g1, g2, g3, 0.4, 15).validated("j")  # the gains' own Hurwitz check agrees


def test_the_pid_error_poles_are_where_the_placement_puts_them():
    kp, ki, kd = tuning.pid_gains(20.0, 0.25)
    np.testing.assert_allclose([1.0, kd, kp, ki], np.poly([-20.0, -20.0, -5.0]), rtol=1e-12)


def test_the_front_and_its_compromise():
    points = [(1.0, 10.0), (2.0, 2.0), (3.0, 1.0), (2.5, 2.5), (10.0, 0.9)]
    front = tuning.pareto(points)
    assert front == [0, 1, 2, 4]  # (2.5, 2.5) is dominated by (2, 2)
    assert tuning.best_compromise(points, front) == 1
    assert tuning.at_effort(points, front, 2.0) == 1
    assert tuning.at_effort(points, front, 0.5) is None


def test_the_strict_match_asks_for_no_more_effort_in_every_scenario():
    errors = [1.0, 2.0, 3.0]
    efforts = [{"a": 50.0, "b": 300.0}, {"a": 100.0, "b": 90.0}, {"a": 90.0, "b": 80.0}]
    # the first is calmest in the worst case's scenario (a) but not in b: only the last two qualify
    assert tuning.at_effort_everywhere(errors, efforts, {"a": 100.0, "b": 100.0}) == 1
    assert tuning.at_effort_everywhere(errors, efforts, {"a": 95.0, "b": 100.0}) == 2
    assert tuning.at_effort_everywhere(errors, efforts, {"a": 10.0, "b": 100.0}) is None
    assert tuning.at_effort_everywhere(errors, [{"a": 1.0}] * 3, {"a": 5.0, "c": 5.0}) is None  # c unscored


def test_a_trial_s_values_are_valid_gains_for_every_space():
    base = controller_values("tuned")
    for controller, space in tuning.SPACES.items():
        for corner in (0, 1):
            params = {k: v[corner] for k, v in space.items()}
            values = tuning.gain_values(controller, params, base)
            gains_from(values)
            pid_gains_from(values)
            assert make_controller(tuning.MODES.get(controller, controller), values) is not None
            if controller == "cascade":
                assert values["cascade_ratio"] == space["cascade_ratio"][corner]
    values = tuning.gain_values("ehgo", {"base_joint.bandwidth": 100.0, "shoulder_joint.bandwidth": 50.0,
                                         "arm_joint.bandwidth": 80.0, "sigma_ratio": 0.5, "alpha1": 10.0,
                                         "alpha2": 20.0}, base)
    assert values["shoulder_joint.epsilon"] == pytest.approx(0.02)
    assert values["wrist_joint.epsilon"] == base["wrist_joint.epsilon"]
    assert (values["arm_joint.gamma1"], values["arm_joint.gamma3"]) == (2.5, 0.5)


@pytest.mark.parametrize(("text", "names"), [
    ("scenarios: []", "scenarios"),
    ("scenarios: [nominal, no-such-scenario]", "no-such-scenario"),
    ("scenarios: [nominal]\nduration_s: 1.0\ntransient_s: 3.0", "transient_s"),
    ("scenarios: [nominal]\nepochs: 3", "unknown key"),
    ("scenarios: [nominal]\nnoisy: {nominal: []}", "noisy"),
    ("scenarios: [nominal]\nnoisy: {nominal: [0.0]}", "noise levels > 0"),
    ("scenarios: [nominal]\nnoisy: {no-such-scenario: [1]}", "no-such-scenario"),
    ("twins: {draws: robustness/default.yaml, seed: 2026, n: 4}", "seed other than the draws' own"),
    ("twins: {draws: robustness/default.yaml, seed: 7}", "twins needs exactly"),
    ("twins: {draws: no-such-file.yaml, seed: 7, n: 4}", "twins:"),
])
def test_a_bad_training_file_is_refused_naming_the_key(tmp_path, text, names):
    path = tmp_path / "train.yaml"
    path.write_text(text)
    with pytest.raises(tuning.TrainingError, match=names) as err:
        tuning.load_training(path)
    assert str(path) in str(err.value)


def test_a_noisy_entry_is_its_scenario_again_at_each_noise_level():
    """config/tuning/train_noisy.yaml: train.yaml's scenarios, then the nominal circle at 0.5, 1 and 3 counts
    (encoder-noise is 2): the same twin as the scenario's but the noise, and seed 1."""
    from qarm_sim.specs import ENCODER_RESOLUTION

    plain = tuning.load_training(REPO / "config" / "tuning" / "train.yaml")
    noisy = tuning.load_training(REPO / "config" / "tuning" / "train_noisy.yaml")
    assert noisy.names == [*plain.names, "nominal-noise-0.5", "nominal-noise-1", "nominal-noise-3"]
    assert noisy.sims[: len(plain.sims)] == plain.sims
    for sim, counts in zip(noisy.sims[len(plain.sims):], (0.5, 1.0, 3.0), strict=True):
        assert sim == {**noisy.sims[plain.names.index("nominal")], "encoder_noise_std": counts * ENCODER_RESOLUTION,
                       "seed": 1}
    two = noisy.sims[plain.names.index("encoder-noise")]["encoder_noise_std"]
    assert two == pytest.approx(2.0 * ENCODER_RESOLUTION, rel=1e-3)  # the shipped noisy scenario: 2 counts


def test_training_twins_are_the_robustness_draws_under_another_seed():
    """config/tuning/train_twins.yaml: twins 0..23 of config/robustness/default.yaml drawn with seed 7, none of
    them a twin that scripts/robustness scores (seed 2026)."""
    import dataclasses

    from ehgo_control.experiment.studies import monte_carlo as mc

    train = tuning.load_training(REPO / "config" / "tuning" / "train_twins.yaml")
    dist = mc.load(REPO / "config" / "robustness" / "default.yaml")
    assert train.names == [f"twin-7-{i}" for i in range(24)]
    assert train.sims == dataclasses.replace(dist, seed=7).twins(24)
    scored = dist.twins(1000)
    assert not any(s in scored for s in train.sims)
    assert (train.duration_s, train.transient_s) == (dist.duration_s, dist.transient_s)


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "train.yaml"
    path.write_text("scenarios: [nominal, encoder-noise]\nduration_s: 1.0\ntransient_s: 0.5\n")
    return path


def _tune(tmp_path, *args):
    return tune.main(["--train", str(tmp_path / "train.yaml"), "--no-progress",
                      "--storage", f"sqlite:///{tmp_path / 'studies.db'}", *args])


def test_a_tiny_study_writes_gains_a_run_can_use_and_is_reproducible(tmp_path, tiny, capsys):
    out = tmp_path / "best.yaml"
    assert _tune(tmp_path, "--controller", "ehgo", "--trials", "3", "--seed", "7", "--study", "a",
                 "--out", str(out)) == 0
    assert _tune(tmp_path, "--controller", "ehgo", "--trials", "3", "--seed", "7", "--study", "b",
                 "--out", str(tmp_path / "b.yaml")) == 0
    storage = f"sqlite:///{tmp_path / 'studies.db'}"
    a = optuna.load_study(study_name="a", storage=storage)
    b = optuna.load_study(study_name="b", storage=storage)
    assert [t.params for t in a.trials] == [t.params for t in b.trials]  # the seed fixes the search
    assert [t.values for t in a.trials] == [t.values for t in b.trials]
    values = params_file_values(out, "ehgo_controller")
    gains_from({**controller_values("tuned"), **values})
    pick = tune.front_of(a)["compromise"]
    assert values["base_joint.epsilon"] == pytest.approx(1.0 / pick.params["base_joint.bandwidth"])
    assert values["mode"] == "ehgo"  # the file selects what it was tuned for (run_experiment --gains FILE)
    assert (tmp_path / "best_front.png").is_file() is False and (tmp_path / "a_front.png").is_file()
    assert "best compromise: trial" in capsys.readouterr().out
    # Resuming adds trials to the same study.
    assert _tune(tmp_path, "--controller", "ehgo", "--trials", "2", "--study", "a", "--out", str(out)) == 0
    assert len(optuna.load_study(study_name="a", storage=storage).trials) == 5


def test_two_processes_share_one_study_file(tmp_path, tiny):
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    cmd = [sys.executable, "-m", "ehgo_control.experiment.studies.tune", "--controller", "pid", "--trials", "2",
           "--train", str(tiny), "--storage", storage, "--study", "shared", "--no-progress"]
    procs = [subprocess.Popen([*cmd, "--seed", str(seed), "--out", str(tmp_path / f"w{seed}.yaml")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for seed in (1, 2)]
    for p in procs:
        _out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    study = optuna.load_study(study_name="shared", storage=storage)
    assert len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]) == 4
    assert len({tuple(sorted(t.params.items())) for t in study.trials}) == 4  # different seeds, different trials


def test_compare_writes_both_picks_and_the_verdict(tmp_path, tiny, capsys):
    for controller in ("ehgo", "pid"):
        assert _tune(tmp_path, "--controller", controller, "--trials", "2", "--study", controller,
                     "--out", str(tmp_path / f"{controller}.yaml")) == 0
    gains = tmp_path / "robust.yaml"
    assert _tune(tmp_path, "--compare", "--studies", "ehgo", "pid", "--write", str(gains),
                 "--out", str(tmp_path / "cmp")) == 0
    text = capsys.readouterr().out
    assert "| nominal |" in text and "| encoder-noise |" in text and "At matched effort" in text
    values = params_file_values(gains, "ehgo_controller")
    storage = f"sqlite:///{tmp_path / 'studies.db'}"
    pid = tune.front_of(optuna.load_study(study_name="pid", storage=storage))["compromise"]
    kp, _ki, _kd = tuning.pid_gains(pid.params["arm_joint.bandwidth"], pid.params["integral_ratio"])
    assert values["arm_joint.pid_kp"] == pytest.approx(kp)
    assert "ehgo: study ehgo" in gains.read_text() and "pid: study pid" in gains.read_text()
    assert values["mode"] == "ehgo"  # the file selects the family's pick; --controller pid the PID beside it
    assert (tmp_path / "cmp" / "fronts.png").is_file()


def test_compare_pairs_a_variant_with_the_equally_informed_pid(tmp_path, tiny, capsys):
    """The Kalman filter's study against a PID tuned on the speed reading: the file holds both picks and
    what the PID knew (pid_use_speed, from its study's base), and the verdict names the variant."""
    assert _tune(tmp_path, "--controller", "kalman", "--trials", "2", "--study", "k",
                 "--out", str(tmp_path / "k.yaml")) == 0
    assert _tune(tmp_path, "--controller", "pid", "--trials", "2", "--study", "ps", "--out", str(tmp_path / "ps.yaml"),
                 "--base", str(config_dir() / "tuning" / "pid_speed.yaml")) == 0
    gains = tmp_path / "kalman_robust.yaml"
    assert _tune(tmp_path, "--compare", "--studies", "k", "ps", "--write", str(gains), "--out",
                 str(tmp_path / "cmp")) == 0
    assert "| scenario | Kalman filter tool error (mm) |" in capsys.readouterr().out
    values = params_file_values(gains, "ehgo_controller")
    storage = f"sqlite:///{tmp_path / 'studies.db'}"
    studies = {n: optuna.load_study(study_name=n, storage=storage) for n in ("k", "ps")}
    assert values["pid_use_speed"] is True
    assert values["mode"] == "kalman" and selected_controller(str(gains)) == "kalman"
    rates = values["kalman_sigma_rate"]
    trials = studies["k"].trials
    assert any(rates[:3] == pytest.approx([t.params[f"{j}.sigma_rate"] for j in tuning.ARM]) for t in trials)
    assert make_controller("pid", {**controller_values("tuned"), **values}).uses_speed  # type: ignore[union-attr]
    assert make_controller("kalman", {**controller_values("tuned"), **values}) is not None
    strict = tmp_path / "strict.yaml"  # --match every: no more TV(u) than the PID's in any scenario, if one is
    assert _tune(tmp_path, "--compare", "--match", "every", "--studies", "k", "ps", "--write", str(strict),
                 "--out", str(tmp_path / "cmp")) == 0
    pid = tune.front_of(studies["ps"])["compromise"]
    done = [t for t in studies["k"].trials if t.values]
    calm = [t for t in done if all(tune.tv_by_scenario(t)[s] <= v for s, v in tune.tv_by_scenario(pid).items())]
    text = capsys.readouterr().out
    if calm:
        best = min(calm, key=lambda t: t.values[0])
        assert f"in every scenario is trial {best.number}" in text and f"trial {best.number}:" in strict.read_text()
    else:
        assert "No Kalman filter front point is that calm" in text
    accurate = tmp_path / "accurate.yaml"  # --match accurate: each family's most accurate trial, at its own effort
    assert _tune(tmp_path, "--compare", "--match", "accurate", "--studies", "k", "ps", "--write", str(accurate),
                 "--out", str(tmp_path / "cmp")) == 0
    best_k = min(done, key=lambda t: t.values[0])
    best_p = min((t for t in studies["ps"].trials if t.values), key=lambda t: t.values[0])
    text = capsys.readouterr().out
    assert f"the Kalman filter's trial {best_k.number} " in text and f"the PID's trial {best_p.number} " in text
    assert "Each at its own effort" in text and "At matched effort" not in text
    assert f"study k, 2 trials, trial {best_k.number}:" in accurate.read_text()
    assert f"study ps, 2 trials, trial {best_p.number}:" in accurate.read_text()


@pytest.mark.parametrize(("controller", "gains"), [("kalman", "friction_robust.yaml"), ("tone", "tone_robust.yaml")])
def test_a_start_point_gives_back_the_gains_it_was_read_from(controller, gains):
    shipped = controller_values(gains)
    point = tuning.start_params(controller, shipped)
    assert set(point) == set(tuning.SPACES[controller])
    values = tuning.gain_values(controller, point, controller_values("tuned"))
    for key in ("kalman_angle_std", "kalman_speed_std", "arm_joint.alpha1", "base_joint.alpha2"):
        assert values[key] == pytest.approx(shipped[key])
    assert values["kalman_sigma_rate"][:3] == pytest.approx(shipped["kalman_sigma_rate"][:3])
    if controller == "tone":
        assert values["kalman_tone_rate"][:3] == pytest.approx(shipped["kalman_tone_rate"][:3])
        # no gate in the file (0): the space's floor, 1, which is always met as well
        assert values["kalman_tone_gate"] == max(1.0, float(shipped.get("kalman_tone_gate", 0.0)))
    low = tuning.start_params(controller, {**shipped, "kalman_angle_std": 1e-9})  # clipped into the space
    assert low["angle_std"] == tuning.SPACES[controller]["angle_std"][0]
    with pytest.raises(tuning.TrainingError, match="pid"):
        tuning.start_params("pid", shipped)


def test_the_constraints_against_an_opponent_are_its_worst_ratios_less_one():
    mine = {"a": {"ee_error_max_mm": 1.0, "u_tv_per_s": 90.0}, "b": {"ee_error_max_mm": 3.0, "u_tv_per_s": 200.0}}
    theirs = {"a": {"ee_error_max_mm": 2.0, "u_tv_per_s": 100.0}, "b": {"ee_error_max_mm": 2.0, "u_tv_per_s": 400.0}}
    assert tuning.against(mine, theirs) == pytest.approx([0.5, -0.1])  # b's error 1.5x theirs, a's TV 0.9x
    assert max(tuning.against(theirs, theirs)) == pytest.approx(0.0)  # level with them: feasible
    with pytest.raises(tuning.TrainingError, match="scored on"):
        tuning.against(mine, {"a": theirs["a"]})


def test_a_study_against_a_pid_keeps_to_what_beats_it_in_every_scenario(tmp_path, tiny, capsys):
    """The internal-model filter (`tone`) tuned against a PID study's pick: each trial's constraints are its
    worst ratios to that pick's scores, its compromise and --compare --match every take only trials within
    them, and the file selects the Kalman mode with the trial's tone rate."""
    assert _tune(tmp_path, "--controller", "pid", "--trials", "2", "--study", "p", "--base", "twins_robust.yaml",
                 "--out", str(tmp_path / "p.yaml")) == 0
    assert _tune(tmp_path, "--controller", "tone", "--trials", "3", "--study", "t", "--against", "p",
                 "--base", "tone_robust.yaml", "--start", "tone_robust.yaml", "--out", str(tmp_path / "t.yaml")) == 0
    storage = f"sqlite:///{tmp_path / 'studies.db'}"
    studies = {n: optuna.load_study(study_name=n, storage=storage) for n in ("t", "p")}
    pid = tune.front_of(studies["p"])["compromise"]
    assert studies["t"].user_attrs["against"] == ["p", pid.number]
    assert studies["t"].trials[0].params == tuning.start_params("tone", controller_values("tone_robust.yaml"))
    theirs = pid.user_attrs["per_scenario"]
    for trial in studies["t"].trials:
        mine = trial.user_attrs["per_scenario"]
        worst = [max(mine[s][m] / theirs[s][m] for s in theirs) - 1.0 for m in ("ee_error_max_mm", "u_tv_per_s")]
        assert [trial.constraints[k] for k in ("error", "tv")] == pytest.approx(worst)
    ok = [t for t in studies["t"].trials if max(t.constraints.values()) <= 0.0]
    assert (tune.front_of(studies["t"])["compromise"] in ok) or not ok
    gains = tmp_path / "tone.yaml"
    assert _tune(tmp_path, "--compare", "--match", "every", "--studies", "t", "p", "--write", str(gains),
                 "--out", str(tmp_path / "cmp")) == 0
    text = capsys.readouterr().out
    values = params_file_values(gains, "ehgo_controller")
    assert values["mode"] == "kalman" and values["pid_use_speed"] is True
    if ok:
        best = min(ok, key=lambda t: t.values[0])
        assert f"in every scenario is trial {best.number}" in text
        assert values["kalman_tone_rate"][:3] == pytest.approx([best.params["tone_rate"]] * 3)
        assert values["kalman_tone_gate"] == pytest.approx(best.params["tone_gate"])
    else:  # the nearest miss: the least violation, as Optuna sums it
        near = min(studies["t"].trials, key=lambda t: sum(max(v, 0.0) for v in t.constraints.values()))
        assert f"the nearest (trial {near.number}) is shown: at worst {1 + near.constraints['error']:.2f}x" in text
    assert values["kalman_tone_rate"][3] == 0.0  # the wrist keeps the base's
    # Resumed against another study, or against one trained on other scenarios: refused.
    assert _tune(tmp_path, "--controller", "tone", "--trials", "1", "--study", "t", "--against", "t") == 2
    other = tmp_path / "other.yaml"
    other.write_text("scenarios: [nominal]\nduration_s: 1.0\ntransient_s: 0.5\n")
    assert tune.main(["--train", str(other), "--no-progress", "--storage", storage, "--controller", "tone",
                      "--trials", "1", "--study", "t2", "--against", "p"]) == 2
    err = capsys.readouterr().err
    assert "against" in err and "training scenarios are not this study's" in err and err.count("\n") == 2
    assert _tune(tmp_path, "--controller", "tone", "--trials", "1", "--study", "t3", "--against", "nosuch") == 2
    assert "--against nosuch: no such study in sqlite:///" in capsys.readouterr().err


def test_bad_options_are_one_line_errors(tmp_path, tiny, capsys):
    assert _tune(tmp_path, "--trials", "0") == 2
    assert _tune(tmp_path, "--compare", "--studies", "nope", "nada") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and err[0].startswith("tune: error:") and err[1].startswith("tune: error:")


def test_the_shipped_robust_gains_select_the_variant_beside_an_equally_informed_pid():
    """config/robust.yaml: the best EHGO-family variant (its mode) and the PID tuned knowing what it knows;
    config/ehgo_robust.yaml: the paper's EHGO and its PID, tuned the same way."""
    values = controller_values("robust")
    variant = selected_controller("robust")
    text = (REPO / "config" / "robust.yaml").read_text()
    spaces = [line.split(":")[0][2:] for line in text.splitlines() if line.startswith("# ") and ": study " in line]
    assert spaces[-1] == "pid" and len(spaces) == 2  # the variant's study, then its PID's
    assert variant == values["mode"] == tuning.MODES.get(spaces[0], spaces[0]) == "kalman"
    assert max(values["kalman_tone_rate"]) > 0 and values["kalman_tone_gate"] > 1  # the gated internal model
    controller = make_controller(variant, values)
    pid = make_controller("pid", values)
    assert controller is not None and pid is not None
    assert getattr(controller, "uses_speed", False) and getattr(pid, "uses_speed", False)  # both read the speed
    values = controller_values("ehgo_robust")
    gains_from(values)
    pid_gains_from(values)
    assert selected_controller("ehgo_robust") == "ehgo"
    assert "# ehgo: study" in (REPO / "config" / "ehgo_robust.yaml").read_text()


def test_a_drawn_front_and_its_star_share_units(tmp_path):
    """The trials, the front and the star (the gains written) are all (TV of u, tool error): the star
    sits on its trial's point, and the axes hold mm on y and 1/s on x (a regression: the trials were
    drawn as (error, TV) beside a star at (TV, error))."""
    from types import SimpleNamespace


    points = [(2.5, 3000.0), (3.0, 2000.0), (4.0, 1500.0), (5.0, 2500.0)]  # (mm, 1/s)
    trials = [SimpleNamespace(values=p, number=i) for i, p in enumerate(points)]
    front = tuning.pareto(points)
    fronts = {"ehgo": {"all": trials, "points": points, "front": front, "compromise": trials[1]}}
    ax = fronts_figure.draw_fronts(fronts, tmp_path / "fronts.png")
    assert (tmp_path / "fronts.png").stat().st_size > 0
    cloud, star = (c.get_offsets() for c in ax.collections)
    np.testing.assert_allclose(sorted(map(tuple, cloud)), sorted((tv, mm) for mm, tv in points))
    assert tuple(star[0]) == (2000.0, 3.0) and tuple(star[0]) in set(map(tuple, cloud))
    assert ax.get_ylabel().endswith("(mm)") and ax.get_xlabel().endswith("(1/s)")
    x_lo, x_hi = ax.get_xlim()
    assert x_lo < 1500.0 and x_hi > 3000.0  # the trials' TV on x


def test_head_to_head_counts_the_points_behind_and_the_calmer_ones():
    rows = [(1.0, 2.0, 10.0, 20.0), (2.0, 2.0, 20.0, 20.0), (3.0, 2.0, 5.0, 20.0), (1.0, 2.0, 30.0, 20.0)]
    assert tuning.head_to_head(rows) == ([2], 3)
    assert tuning.head_to_head([]) == ([], 0)


def test_the_written_file_carries_what_both_studies_bases_knew_and_refuses_two_different_models():
    """--compare --write: the observer's kalman_nominal, the PID's pid_use_speed and pid_nominal, and the one
    nominal model they share; two different models are not equally informed."""
    kalman = controller_values(str(config_dir() / "tuning" / "kalman_friction.yaml"))
    pid = controller_values(str(config_dir() / "tuning" / "pid_friction.yaml"))
    assert tuning.informed_values(kalman, pid) == {"pid_use_speed": True, "pid_nominal": True, "kalman_nominal": True,
                                                 "nominal_model": "nominal_friction.yaml"}
    plain = controller_values(str(config_dir() / "tuning" / "pid_speed.yaml"))
    assert tuning.informed_values(controller_values("tuned"), plain) == {"pid_use_speed": True}
    with pytest.raises(tuning.TrainingError, match="different nominal models"):
        tuning.informed_values(kalman, {**pid, "nominal_model": "nominal_model.yaml"})
