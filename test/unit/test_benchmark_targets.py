"""The benchmark's targets (issue 28): ratios against baselines of the same run, met or not."""

from __future__ import annotations

import pytest

from ehgo_control.experiment.reports.benchmark import step_cost
from ehgo_control.experiment.reports.benchmark.targets import TARGETS, table, targets


def _res(run_wall: float, stepping: float, analyze: float) -> dict:
    return {"user_run": {"run_wall_s": run_wall, "stepping_s": stepping, "analyze_run_s": analyze},
            "echo": {"round_trips_per_s": 2000.0},
            "loops": {"processes_lockstep": {"steps_per_s": 700.0}, "composed_lockstep": {"steps_per_s": 1100.0}},
            "cores": {"sweep_real_time_factor": 100.0}, "monte_carlo": {"in_process_twin_s_per_s": 80.0},
            "wall_s": {"cores": 60.0, "loops": 150.0}, "full": 0.0}


def test_each_target_is_its_ratio_and_its_verdict():
    got = targets(_res(30.0, 20.0, 2.0), {"wall_s": 540.0})
    assert set(got) == set(TARGETS)
    assert got["run_experiment_wall_over_stepping"]["value"] == pytest.approx(1.5)
    assert not got["run_experiment_wall_over_stepping"]["met"]
    assert got["analyze_run_over_stepping"]["value"] == pytest.approx(0.1)
    assert got["analyze_run_over_stepping"]["met"]
    assert got["processes_lockstep_over_echo_floor"]["value"] == pytest.approx(0.35)
    assert not got["processes_lockstep_over_echo_floor"]["met"]  # a floor ratio must reach its target
    assert got["composed_lockstep_over_echo_floor"]["met"]
    assert got["monte_carlo_over_sweep_per_twin_step"]["value"] == pytest.approx(1.25)
    assert got["benchmark_default_min"]["value"] == pytest.approx(3.5)
    assert got["suite_min"]["met"]
    assert "| run_experiment_wall_over_stepping | 1.5 | <= 1.3 | NO |" in table(got)


def test_what_was_not_measured_is_left_out():
    res = _res(26.0, 20.0, 2.0)
    del res["monte_carlo"]
    res["full"] = 1.0  # a --full run is not the default benchmark's time
    got = targets(res, None)
    assert "monte_carlo_over_sweep_per_twin_step" not in got and "benchmark_default_min" not in got
    assert "suite_min" not in got
    assert got["run_experiment_wall_over_stepping"]["met"]


def _graph() -> dict[str, list[str]]:
    return {"/qarm/joint_states": ["ehgo_controller", "recorder", "trajectory"],
            "/clock": ["ehgo_controller", "recorder", "trajectory"],
            "/qarm/ground_truth": ["ehgo_controller", "recorder"], "/qarm/pwm_duty": ["recorder"],
            "/qarm/joint_effort_cmd": ["qarm_sim", "recorder"], "/qarm/observer_state": ["recorder"],
            "/qarm/controller_state": ["recorder"], "/qarm/sigma_true": ["recorder"],
            "/qarm/diagnostics": ["recorder"], "/qarm/reference": ["ehgo_controller", "recorder"]}


COSTS = {"publish_us_base": 40.0, "publish_us_per_reader": 10.0, "take_us_per_message": 60.0, "take_us_per_wake": 50.0}


def test_the_step_split_counts_each_subscription_and_each_wake_up():
    s = step_cost.split(_graph(), COSTS, {"a": 0.5, "b": 0.5}, steps_per_s=500.0, controller_step_us=20.0,
                        sim_step_us=30.0, cores=2)
    rows = {r["topic"]: r for r in s["rows"]}
    assert set(rows) == {"joint_states", "/clock", "ground_truth", "pwm_duty", "joint_effort_cmd", "observer_state",
                         "controller_state", "sigma_true"}  # per step only: not diagnostics, not the windows
    assert rows["/clock"]["send_us"] == 70.0 and rows["/clock"]["take_us"] == 180.0  # 3 subscriptions
    assert {t for t, r in rows.items() if r["analysis_only"]} == {"ground_truth", "pwm_duty", "observer_state",
                                                                 "controller_state", "sigma_true"}
    # The reader processes of each publisher: the arm's 3 (controller, recorder, trajectory), the controller's 2.
    assert s["wakes"] == 5
    messages = sum(40 + 10 * n + 60 * n for n in (3, 3, 2, 1, 2, 1, 1, 1))
    assert s["messages_us"] == pytest.approx(messages)
    assert s["modelled_us"] == pytest.approx(messages + 5 * 50)
    assert s["measured_us"] == pytest.approx(2000.0)  # one core's worth at 500 steps/s
    assert s["rest_us"] == pytest.approx(2000.0 - messages - 250)
    # The state to 3 readers and its command to 2, each taken after a wake-up, and both steps.
    assert s["critical_path_us"] == pytest.approx(2 * 40 + 10 * 5 + 2 * 110 + 50)
    assert s["cpu_bound_steps_per_s"] == pytest.approx(1000.0)
    text = step_cost.table(s, 3000.0)
    assert "| sigma_true (analysis only) | ehgo_controller | 1: recorder | 50 | 60 | 110 |" in text
    assert "0.4 of it (1200 steps/s) needs at most 1667 us of CPU per step on 2 cores" in text


def test_the_user_run_targets_are_the_medians_of_the_runs(monkeypatch, tmp_path):
    """Three runs, each timed: every target ratio is its median over them, the split is the median run's."""
    from ehgo_control.experiment.reports.benchmark import targets as tg

    walls = iter([(13.0, 10.0, 1.0), (15.0, 10.0, 2.5), (12.0, 10.0, 1.8)])

    def fake(folder):
        wall, stepping, analyze = next(walls)
        return {"run_wall_s": wall, "start_up_s": 1.0, "stepping_s": stepping, "after_stepping_s": wall - 11.0,
                "analyze_run_s": analyze}

    monkeypatch.setattr(tg, "_user_run", fake)
    ur = tg.bench_user_run(tmp_path, runs=3)
    assert len(ur["runs"]) == 3 and ur["run_wall_s"] == 13.0  # the median run by its run_experiment ratio
    got = targets({"user_run": ur}, None)
    assert got["run_experiment_wall_over_stepping"]["value"] == pytest.approx(1.3)
    assert got["analyze_run_over_stepping"]["value"] == pytest.approx(0.18)  # not the median run's 0.1
