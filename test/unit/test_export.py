"""Results tables (run_experiment --all, tune --compare) as tidy tables in parquet, MATLAB and CSV."""

from __future__ import annotations

import json

import pandas as pd
from scipy.io import loadmat

from ehgo_control.analysis.export import export_table, results_file, results_rows


def test_the_matrix_and_the_verdict_become_one_row_per_run_and_per_scenario(tmp_path):
    rows = [{"scenario": "nominal", "controller": "ehgo", "gains": "tuned", "ee_err_max_mm": 0.5, "u_tv_per_s": None},
            {"scenario": "nominal", "controller": "pid", "gains": "tuned", "ee_err_max_mm": 0.4, "u_tv_per_s": 900.0}]
    (tmp_path / "matrix").mkdir()
    (tmp_path / "matrix" / "summary.json").write_text(json.dumps(
        {"rows": rows, "runs": {"nominal_ehgo_tuned": "runs/a", "nominal_pid_tuned": "runs/b"}}))
    kind, table, _info = results_rows(results_file(tmp_path / "matrix"))
    assert kind == "matrix" and [r["run"] for r in table] == ["runs/a", "runs/b"]
    back = pd.read_parquet(export_table(table, kind, "parquet", tmp_path / "out"))
    assert back["ee_err_max_mm"].tolist() == [0.5, 0.4] and back["run"].tolist() == ["runs/a", "runs/b"]
    (tmp_path / "tune").mkdir()
    (tmp_path / "tune" / "verdict.json").write_text(json.dumps(
        {"rows": [{"scenario": "nominal", "ehgo_mm": 1.0, "pid_mm": 2.0, "ehgo_tv": 10.0, "pid_tv": 20.0}],
         "matched_effort": True, "ehgo_trial": 3, "pid_trial": 4}))
    kind, table, info = results_rows(tmp_path / "tune" / "verdict.json")
    assert kind == "tuning" and info["ehgo_trial"] == 3
    mat = loadmat(export_table(table, kind, "mat", tmp_path / "out", info), squeeze_me=True, struct_as_record=False)
    assert mat["tuning"].pid_mm == 2.0 and mat["tuning"].scenario == "nominal" and mat["info"].pid_trial == 4
    csv = pd.read_csv(export_table(table, kind, "csv", tmp_path / "out"))
    assert csv.loc[0, "ehgo_tv"] == 10.0
    assert results_file(tmp_path) is None
