"""The benchmark's targets (issue 28): ratios against baselines of the same run, met or not."""

from __future__ import annotations

import pytest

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
