"""Benchmark: the real arm's node on the twin board against the twin's own node, both on the wall clock.

The same scenario through `run_experiment --arm hil-twin` and `--arm sim --clock wall`, one after the
other in the same run; the figure is the ratio of their tool errors, both from the measured angles
(what a real arm's run has). On a quiet machine the HIL path stays within 20 % of the sim's; on a busy
one both degrade, the HIL path more, as a real arm would: its time does not wait for the host.

    python -m ehgo_control.experiment.reports.benchmark.hil [--duration 8]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ehgo_control import scenarios
from ehgo_control.experiment.run.runner import RunSpec, run_one


def bench_hil_twin(tmp: Path, duration_s: float = 8.0, scenario: str = "disturbance") -> dict[str, Any]:
    scen = scenarios.load(scenario)
    out: dict[str, Any] = {}
    for arm in ("hil-twin", "sim"):
        _folder, m = run_one(RunSpec(scen, "tuned", duration_s, "wall", out=tmp / f"hil_bench_{arm}", progress=False,
                                     arm=arm))
        seen = m["measured_angles"]
        out[arm.replace("-", "_")] = {
            "ee_rms_mm": seen["ee_error_rms_m"] * 1e3, "ee_max_mm": seen["ee_error_max_m"] * 1e3,
            "late_fraction": m["late_commands"] / max(1, m["samples"]), "skipped_periods": m.get("skipped_periods", 0)}
    out["ratio_ee_rms"] = out["hil_twin"]["ee_rms_mm"] / out["sim"]["ee_rms_mm"]
    out["ratio_ee_max"] = out["hil_twin"]["ee_max_mm"] / out["sim"]["ee_max_mm"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.hil", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    args = ap.parse_args(argv)
    res = bench_hil_twin(args.out, args.duration)
    for key, value in res.items():
        print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
