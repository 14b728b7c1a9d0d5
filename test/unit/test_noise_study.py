"""scripts/noise_study: its points, its intervals, its line-up, and a small study end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO
from scipy import stats

from ehgo_control.control.gain_files import gains_path
from ehgo_control.experiment.studies import noise
from qarm_sim.specs import ENCODER_RESOLUTION


def test_the_points_sweep_noise_at_the_twin_s_delay_then_the_delay_at_two_counts():
    pts = noise.points(["nominal"])
    assert [(p.noise_counts, p.delay_steps) for p in pts] == [(0.0, 1), (0.5, 1), (1.0, 1), (2.0, 1), (3.0, 1),
                                                              (2.0, 0), (2.0, 2), (2.0, 4)]
    dist = noise.distributions(noise.Point("disturbance", 2.0, 4), 10, 10.0, 2.0)
    twins = dist.twins(10)
    assert all(t["encoder_noise_std"] == 2.0 * ENCODER_RESOLUTION and t["speed_delay_steps"] == 4 for t in twins)
    assert all(t["disturbance_enabled"] == [True, True, True, False] for t in twins)
    assert len({t["seed"] for t in twins}) == 10 and 1 not in {t["seed"] for t in twins}  # not the tuner's seed


def test_the_interval_is_student_s_t_over_the_seeds():
    x = [1.0, 2.0, 4.0, 3.5, 2.2]
    got = noise.interval(x)
    low, high = stats.t.interval(0.95, 4, loc=np.mean(x), scale=np.std(x, ddof=1) / np.sqrt(5))
    assert got["mean"] == pytest.approx(np.mean(x)) and (got["low"], got["high"]) == pytest.approx((low, high))
    assert noise.interval([2.0, 2.0]) == {"mean": 2.0, "low": 2.0, "high": 2.0, "n": 2}


def test_a_bad_line_up_is_refused_in_one_line():
    with pytest.raises(ValueError, match="the mode must be one of"):
        noise.parse_controllers(["warp/tuned"])
    with pytest.raises(ValueError, match="share a label"):
        noise.parse_controllers(["a=ehgo/tuned", "a=pid/tuned"])
    with pytest.raises(ValueError, match="nor a file"):
        noise.parse_controllers(["ehgo/no_such_gains"])
    assert noise.parse_controllers(["k=kalman/tuned"]) == [noise.Entry("k", "kalman", "tuned")]
    with pytest.raises(ValueError, match="nor a file"):
        noise.parse_controllers(["cascade/sub/cascade_robust.yaml"])  # a name of config/, not a path into it
    assert noise.parse_controllers(["cascade/cascade_robust.yaml"]) == [
        noise.Entry("cascade/cascade_robust", "cascade", "cascade_robust.yaml")]
    assert gains_path("cascade_robust.yaml") == REPO / "config" / "cascade_robust.yaml"


def test_a_small_study_writes_its_table_json_and_figure(tmp_path, capsys):
    rc = noise.main(["--controllers", "ehgo/tuned", "kalman=kalman/tuned", "--seeds", "2", "--duration", "2.5",
                     "--levels", "0", "1", "--delays", "1", "--scenarios", "nominal", "--out", str(tmp_path)])
    assert rc == 0
    printed = capsys.readouterr()
    bar = printed.err.replace("\r", "\n")
    assert "noise_study: 100%" in bar and "8/8" in bar and "robustness" not in bar  # one bar over every run
    data = json.loads((tmp_path / "noise.json").read_text())
    key = "nominal/noise 1/delay 1"
    assert list(data["results"][key]) == ["ehgo/tuned", "kalman"]
    for r in data["results"][key].values():
        assert r["ee_error_max_mm"]["n"] == 2 and r["ee_error_max_mm"]["mean"] > r["ee_error_rms_mm"]["mean"] > 0
        assert r["u_tv_per_s"]["mean"] > 0 and 0 <= r["u_power_above_20hz"]["mean"] <= 1
    assert (tmp_path / "noise.png").stat().st_size > 5_000
    rows = [line for line in printed.out.splitlines() if line.startswith("| nominal |")]
    assert [r.split("|")[2].strip() for r in rows] == ["0", "1"]
    assert all(r.count("**") == 2 for r in rows)  # the best of the row in bold


def _cell(mm: float, tv: float) -> dict:
    return {"ee_error_max_mm": {"mean": mm}, "u_tv_per_s": {"mean": tv}}


def test_the_verdict_counts_each_variant_against_its_own_opponent_point_by_point():
    pts = [{"key": k, "scenario": s, "noise_counts": n, "delay_steps": 1}
           for k, s, n in (("a", "nominal", 0.0), ("b", "nominal", 3.0))]
    data = {"controllers": ["kalman", "pid_speed", "ehgo"], "points": pts,
            "results": {"a": {"kalman": _cell(1.0, 100.0), "pid_speed": _cell(2.0, 90.0), "ehgo": _cell(9.0, 1.0)},
                        "b": {"kalman": _cell(3.0, 50.0), "pid_speed": _cell(2.0, 60.0), "ehgo": _cell(9.0, 1.0)}}}
    lines = noise.verdict(data)
    assert lines == ["- kalman against pid_speed: tool error at or below at 1 of 2 points, TV(u) no higher at 1 of 2; "
                     "behind at nominal at 3 counts, delay 1."]  # ehgo's opponent (pid) is not in the line-up
    data["results"]["b"]["kalman"] = _cell(2.0, 60.0)
    assert noise.verdict(data)[0].endswith("at 2 of 2 points, TV(u) no higher at 1 of 2.")
