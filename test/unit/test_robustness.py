"""Monte-Carlo over uncertain twins: reproducible draws, checked files, the same results on Dask."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from ehgo_control import scenarios
from ehgo_control.control.batch import BatchResult
from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.studies import monte_carlo as mc
from ehgo_control.experiment.studies import robustness
from ehgo_control.experiment.studies.cluster import dask_client
from qarm_ros.files import config_file
from qarm_sim.twin import QArmTwin, TwinConfig

DEFAULT = REPO / "config" / "robustness" / "default.yaml"


def test_twin_i_is_the_same_whatever_n_and_within_its_ranges():
    dist = mc.load(DEFAULT)
    few, many = dist.twins(3), dist.twins(50)
    assert few == many[:3]
    assert few[0] != few[1]
    for sim in many:
        assert 0.7 <= sim["mass_scale"] <= 1.3 and 0.0 <= sim["payload_mass"] <= 0.35
        assert all(0.5 <= c <= 1.5 for c in sim["coulomb_scale"]) and len(sim["viscous_scale"]) == 4
        assert sim["command_delay_steps"] in (0, 1)
        assert sim["disturbance_enabled"] == [True, True, True, False]
        assert 10.0 <= sim["speed_filter_hz"] <= 40.0 and sim["speed_delay_steps"] in (0, 1, 2)
        arm = sim["armature_scale"]  # per-joint bounds: the elbow's from Quanser's DYN to the datasheet's
        assert 1.0 <= arm[2] <= 2.0 and all(0.8 <= arm[k] <= 1.25 for k in (0, 1, 3))
        TwinConfig.from_params(sim)  # every draw is a valid twin
    assert {s["command_delay_steps"] for s in many} == {0, 1}
    assert max(s["armature_scale"][2] for s in many) > 1.25  # the elbow's own, wider range is used
    other = mc.Distributions(dist.specs, seed=dist.seed + 1)
    assert other.twin(0) != few[0]


@pytest.mark.parametrize(("text", "names"), [
    ("draw: {mass_scale: {uniform: [1.3, 0.7]}}", "draw.mass_scale"),
    ("draw: {mass_scale: {uniform: [-1.0, 1.0]}}", "draw.mass_scale"),
    ("draw: {coulomb_scale: {uniform: [-0.5, 1.0], per_joint: true}}", "draw.coulomb_scale"),
    ("draw: {control_rate_hz: {value: 1000.0}}", "draw.control_rate_hz"),
    ("draw: {payload_mass: {normal: [0, 1]}}", "draw.payload_mass"),
    ("draw: {command_delay_steps: {integers: [0, 1.5]}}", "draw.command_delay_steps"),
    ("draw: {armature_scale: {uniform: [[1, 1, 2, 1], [1, 1, 1, 1]], per_joint: true}}", "draw.armature_scale"),
    ("draw: {armature_scale: {uniform: [[1, 1, 1], 2.0], per_joint: true}}", "draw.armature_scale"),
    ("draw: {armature_scale: {uniform: [[0, 1, 1, 1], 2.0], per_joint: true}}", "draw.armature_scale"),
    ("draw: {mass_scale: {uniform: [[0.7, 0.7, 0.7, 0.7], 1.3]}}", "draw.mass_scale"),
    ("sed: 3", "unknown key"),
    ("duration_s: 1.0\ntransient_s: 2.0", "transient_s"),
    ("draw: [1, 2]", "draw must be a mapping"),
    ("draw: {mass_scale: {uniform: [0.7, 1.3]}", "not valid YAML"),
])
def test_a_bad_distributions_file_is_refused_with_a_reason_that_names_it(tmp_path, text, names):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(mc.DistributionError) as err:
        mc.load(path)
    message = str(err.value)
    assert str(path) in message and names in message and "\n" not in message


def test_friction_scales_change_the_model_and_are_validated():
    nominal, scaled = QArmTwin(), QArmTwin(TwinConfig(coulomb_scale=[0.0, 2.0, 1.0, 1.0],
                                                      viscous_scale=[0.5, 1.0, 1.0, 3.0]))
    dofs = nominal.dofs
    assert scaled.model.dof_frictionloss[dofs][0] == 0.0
    assert scaled.model.dof_frictionloss[dofs][1] == 2.0 * nominal.model.dof_frictionloss[dofs][1]
    assert scaled.viscous[0] == pytest.approx(0.5 * nominal.viscous[0])
    assert scaled.viscous[3] == pytest.approx(3.0 * nominal.viscous[3])
    with pytest.raises(ValueError, match="coulomb_scale"):
        TwinConfig(coulomb_scale=[1.0, float("nan"), 1.0, 1.0])
    with pytest.raises(ValueError, match="viscous_scale"):
        TwinConfig(viscous_scale=[1.0, 1.0])


def test_the_armature_scale_scales_the_reflected_inertia_and_is_validated():
    """armature_scale multiplies the MJCF's armature (Quanser's DYN J GR^2) per joint: the elbow at 2 is the
    datasheet's 0.28 kg m^2, and the input gain d(qdd)/du at rest falls with the added inertia."""
    nominal, heavy = QArmTwin(), QArmTwin(TwinConfig.from_params({"armature_scale": [1.0, 1.0, 2.0, 1.0]}))
    dofs = nominal.dofs
    assert nominal.model.dof_armature[dofs][2] == pytest.approx(0.14)
    assert heavy.model.dof_armature[dofs][2] == pytest.approx(0.28)
    assert heavy.model.dof_armature[dofs][0] == nominal.model.dof_armature[dofs][0]
    pose = np.zeros(4)
    assert heavy.input_gain(pose)[2] < 0.8 * nominal.input_gain(pose)[2]
    for bad in ([1.0, 0.0, 1.0, 1.0], [1.0, float("inf"), 1.0, 1.0], [1.0, 1.0]):
        with pytest.raises(ValueError, match="armature_scale"):
            TwinConfig(armature_scale=bad)


def test_without_coulomb_friction_a_small_duty_turns_the_base():
    """The base joint carries no gravity load: a duty below its breakaway moves it only without friction."""
    moved = {}
    for scale in (1.0, 0.0):
        twin = QArmTwin(TwinConfig(coulomb_scale=[scale, 1.0, 1.0, 1.0]))
        twin.set_u(np.array([0.05, 0.0, 0.0, 0.0]))
        for _ in range(250):
            twin.step()
        moved[scale] = abs(float(twin.q[0]))
    assert moved[1.0] < 1e-4 and moved[0.0] > 4e-3  # 0.5 s of a 0.4 % duty


def test_a_local_cluster_gives_the_in_process_results_bit_for_bit():
    dist = mc.load(DEFAULT).with_duration(2.0)
    dist.chunk = 3  # uneven chunks: 8 twins in 3 + 3 + 2
    alone = robustness.evaluate(dist, 8, robustness.compared(), progress=False)
    with dask_client(2, None) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        spread = robustness.evaluate(dist, 8, robustness.compared(), client, progress=False)
    assert list(spread) == list(alone)
    for key in alone:
        assert len(alone[key]) == 8
        assert spread[key] == alone[key], key  # floats compared exactly
    errors = [s["ee_error_max_m"] for s in alone[("ehgo", "tuned")]]
    assert len(set(errors)) == 8  # eight different twins, not one twin eight times


def test_a_study_s_points_submitted_at_once_give_each_point_s_own_results():
    """evaluate_all (noise_study's points in one submission): each point as evaluate() gives it alone, also
    with points of two durations and when the same client is asked again."""
    base = mc.load(DEFAULT)
    dists = [base.with_duration(1.0), base.with_duration(1.5).with_seed(5), base.with_duration(1.0).with_seed(9)]
    which = [("ehgo", "tuned"), ("pid", "tuned")]
    alone = [robustness.evaluate(d, 3, which, progress=False) for d in dists]
    assert alone[0] != alone[2]  # other twins under another seed
    with dask_client(2, None) as client:
        for _ in range(2):
            assert robustness.evaluate_all(dists, 3, which, client, progress=False) == alone
    assert robustness.evaluate_all(dists, 3, which, progress=False) == alone


def test_the_command_writes_its_results_and_the_worst_twins_scenarios(tmp_path, capsys):
    out = tmp_path / "mc"
    rc = robustness.main(["--twins", "5", "--duration", "1.0", "--controllers", "ehgo/tuned", "pid/tuned",
                          "--out", str(out), "--no-progress"])
    assert rc == 0
    data = json.loads((out / "robustness.json").read_text())
    assert data["twins"] == 5 and set(data["summary"]) == {"ehgo/tuned", "pid/tuned"}
    ehgo = data["summary"]["ehgo/tuned"]
    errs = [1000.0 * s["ee_error_max_m"] for s in data["scores"]["ehgo/tuned"]]
    assert ehgo["ee_error_max_mm"]["max"] == pytest.approx(max(errs))
    assert ehgo["ee_error_max_mm"]["p50"] == pytest.approx(float(np.median(errs)))
    assert (out / "robustness_cdf.png").stat().st_size > 10_000
    worst = ehgo["worst"][0]
    assert worst["ee_error_max_mm"] == pytest.approx(max(errs))
    scen = scenarios.load(worst["scenario_file"])
    assert TwinConfig.from_params(scen.sim) == TwinConfig.from_params(mc.load(DEFAULT).twin(worst["twin"]))
    printed = capsys.readouterr().out
    assert f"--scenario {worst['scenario_file']} --controller ehgo --gains tuned" in printed
    assert "| ehgo/tuned |" in printed


def test_a_gain_set_given_as_a_file_names_its_worst_twins_by_the_file(tmp_path):
    out = tmp_path / "mc"
    gains = str(REPO / "config" / "robust.yaml")
    assert robustness.main(["--twins", "3", "--duration", "1.0", "--controllers", f"kalman/{gains}", "--out",
                            str(out), "--no-progress"]) == 0
    worst = json.loads((out / "robustness.json").read_text())["summary"][f"kalman/{gains}"]["worst"]
    assert [Path(w["scenario_file"]).parent for w in worst] == [out / "worst"] * 3
    assert all(Path(w["scenario_file"]).name.startswith("kalman_robust_twin") for w in worst)
    assert len(json.loads((out / "scores.json").read_text())[f"kalman/{gains}"]) == 3


def test_another_seed_draws_the_training_twins_the_tuner_scores(tmp_path):
    from ehgo_control.experiment.studies import tuning

    assert robustness.main(["--twins", "2", "--seed", "7", "--duration", "0.5", "--controllers", "ehgo/tuned",
                            "--out", str(tmp_path), "--no-progress"]) == 0
    data = json.loads((tmp_path / "robustness.json").read_text())
    train = tuning.load_training(config_file("tuning/train_twins.yaml"))
    expected, _ = mc.run_chunk("ehgo", controller_values("tuned"), train.sims[:2], 0.5, data["transient_s"],
                               data["claims"])
    assert data["seed"] == 7 and data["twins"] == 2
    got = [t["ee_error_max_m"] for t in data["scores"]["ehgo/tuned"]]
    assert got == [s["ee_error_max_m"] for s in expected]


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    assert robustness.main(["--twins", "0", "--out", str(tmp_path)]) == 2
    assert robustness.main(["--seed", "-1", "--out", str(tmp_path)]) == 2
    assert robustness.main(["--controllers", "lqr", "--out", str(tmp_path)]) == 2
    assert robustness.main(["--controllers", "kalman/no_such_gains.yaml", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and "--twins" in err[0] and "--seed" in err[1]
    assert "lqr" in err[2] and "no_such_gains" in err[3]
    assert robustness._controllers(["kalman/tuned", "pid"]) == [("kalman", "tuned"), ("pid", "tuned")]


def test_the_table_gives_the_p95_s_interval_and_counts_every_twin_outside_the_bounds():
    """One twin of 1000 outside the bounds is '999 of 1000' (not a rounded 100 %), and the p95's bootstrap
    interval brackets it, about as wide as the spread of p95 over fresh draws of as many twins."""
    rng = np.random.default_rng(3)
    def draw() -> np.ndarray:
        return rng.lognormal(0.5, 0.3, 1000)

    mm = draw()
    scores = [{"ee_error_max_m": e / 1000.0, "joint_error_max_rad": [0.001] * 3, "u_tv_per_s": 100.0,
               "meets_claims": i != 7} for i, e in enumerate(mm)]
    s = mc.summarise(scores)
    low, high = s["ee_error_p95_interval_mm"]
    assert low < s["ee_error_max_mm"]["p95"] < high and s["meets_claims_count"] == 999
    others = [np.percentile(draw(), 95) for _ in range(200)]
    assert 0.6 < (high - low) / (np.percentile(others, 97.5) - np.percentile(others, 2.5)) < 1.6
    text = robustness.table({"summary": {"x/y": s}})
    assert f"| {low:.2f}-{high:.2f} |" in text and "| 999 of 1000 |" in text


def test_update_docs_writes_the_table_the_figure_and_the_readme_line(tmp_path):
    out = tmp_path / "mc"
    robustness.main(["--twins", "3", "--duration", "1.0", "--controllers", "ehgo/tuned", "pid/tuned",
                     "--out", str(out), "--no-progress"])
    data = json.loads((out / "robustness.json").read_text())
    (tmp_path / "docs").mkdir()
    shutil.copy(REPO / "README.md", tmp_path / "README.md")
    shutil.copy(REPO / "docs" / "robustness.md", tmp_path / "docs" / "robustness.md")
    robustness.update_docs(data, out, docs=tmp_path / "docs", options=" --controllers ehgo/tuned pid/tuned")
    page = (tmp_path / "docs" / "robustness.md").read_text()
    assert robustness.table(data) in page and "--twins 3 --controllers ehgo/tuned pid/tuned --update-docs" in page
    assert (tmp_path / "docs" / "figures" / "robustness_cdf.png").is_file()
    readme = (tmp_path / "README.md").read_text()
    p95 = data["summary"]["ehgo/tuned"]["ee_error_max_mm"]["p95"]
    assert "Over 3 uncertain twins" in readme and "tuned gains" in readme
    assert f"p95 {p95:.2f} mm for the EHGO (95 % interval" in readme


def test_the_command_runs_on_any_dask_scheduler_by_its_address(tmp_path):
    """--scheduler tcp://...: a scheduler started elsewhere (here a LocalCluster's), the same results."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        rc = robustness.main(["--twins", "3", "--duration", "1.0", "--controllers", "ehgo/tuned",
                              "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "far"),
                              "--no-progress"])
    assert rc == 0
    rc = robustness.main(["--twins", "3", "--duration", "1.0", "--controllers", "ehgo/tuned", "--out",
                          str(tmp_path / "here"), "--no-progress"])
    assert rc == 0
    far = json.loads((tmp_path / "far" / "robustness.json").read_text())
    here = json.loads((tmp_path / "here" / "robustness.json").read_text())
    assert far["scores"] == here["scores"] and far["layout"].startswith("Dask scheduler tcp://")


def test_a_twin_s_score_says_when_its_tool_error_peaks_after_the_transient():
    t = np.arange(0.0, 3.0, 0.002)
    n = t.size
    tool = np.zeros((n, 3))
    tool[:, 0] = 1e-3 * np.exp(-(((t - 2.3) / 0.05) ** 2))  # 1 mm at 2.3 s
    tool[t < 1.0, 0] = 5e-3  # larger, but in the transient
    zero = np.zeros((n, 4))
    res = BatchResult(t, zero, zero, zero, zero, zero, zero, zero, zero, zero, zero, zero, zero, tool)
    s = mc.score(res, "position", {}, [1.0] * 4, 1.0, {"ee_error_max_m": 0.01}, np.zeros((n, 3)))
    assert s["ee_error_max_m"] == pytest.approx(1e-3) and s["ee_error_max_t_s"] == pytest.approx(2.3)
