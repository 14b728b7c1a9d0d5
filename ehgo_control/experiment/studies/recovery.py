"""Theorem 1 (iii), performance recovery, checked numerically (`run_experiment --recovery`).

For a sweep of epsilon, the output-feedback closed loop (EHGO + eq. 11 + eq. 19) is run
on the twin, and its true tracking error e_k(t, epsilon) = (q - r, qd - r2) is compared
with e_kd(t), that of the state-feedback law of eq. (12) with the true state and the true
sigma (the computed-torque oracle, ehgo_control/baselines.py), on the same reference and
disturbance. The figure is max_t |e_k1(t, eps) - e_kd1(t)| against epsilon, log-log, per
joint, with and without the 12-bit quantisation, plus a run without the saturation of
eq. 19 at the smallest epsilon to show the peaking it tames. Runs in batch mode (the same
cores as the nodes, no DDS; the EHGO runs stepped together by run_sweep), so the sweep
takes seconds, not minutes.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ehgo_control.control.batch import BatchResult, run_batch, run_sweep, sampled_circle
from ehgo_control.control.computed_torque import ComputedTorque
from ehgo_control.control.gains import DEFAULT_MU, DEFAULT_SATURATION, JointGains
from qarm_sim.disturbance import Disturbance
from qarm_sim.twin import QArmTwin, TwinConfig

EPSILONS = (0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002)


def _errors(res: BatchResult) -> np.ndarray:
    """True e1 = q - r per sample and joint."""
    return res.q - res.r


def _twin_config(quantised: bool, disturbed: bool) -> TwinConfig:
    dist = Disturbance(amplitude=[1.0, 1.0, 1.0, 0.0], enabled=[disturbed] * 3 + [False])
    return TwinConfig(disturbance=dist, encoder_resolution=(2 * math.pi / 4096) if quantised else 0.0)


def _gains(eps: float, alpha: float, saturated: bool) -> list[JointGains]:
    return [JointGains(alpha, alpha, eps, 3.0, 3.0, 1.0, mu, s if saturated else math.inf)
            for mu, s in zip(DEFAULT_MU, DEFAULT_SATURATION, strict=True)]


def sweep(alpha: float = 10.0, seconds: float = 4.0, epsilons: tuple[float, ...] = EPSILONS,
          disturbed: bool = True) -> dict[str, Any]:
    """The state-feedback run, then every EHGO run of the sweep stepped as one (batch.run_sweep)."""
    labels = (("quantised", True), ("exact_encoder", False))
    small = epsilons[-1]
    cfg = _twin_config(True, disturbed)
    reference = sampled_circle(cfg.period_ns, round(seconds * cfg.control_rate_hz))
    twin = QArmTwin(cfg)
    oracle = ComputedTorque(twin, _gains(0.01, alpha, True), cfg.xi, cfg.disturbance)
    e_d = _errors(run_batch(twin, oracle, reference, seconds))
    runs = [(eps, quantised, True) for _l, quantised in labels for eps in epsilons]
    runs += [(small, True, False), (small, True, True)]
    results = iter(run_sweep([QArmTwin(_twin_config(quantised, disturbed)) for _e, quantised, _s in runs],
                             [_gains(eps, alpha, saturated) for eps, _q, saturated in runs], reference, seconds,
                             hold="foh"))
    out: dict[str, Any] = {"alpha": alpha, "seconds": seconds, "epsilons": list(epsilons), "curves": {}}
    for label, _quantised in labels:
        dev, peak = [], []
        for _eps in epsilons:
            res = next(results)
            diff = np.abs(_errors(res) - e_d)[:, :3]
            dev.append(np.nanmax(np.where(np.isfinite(diff), diff, np.inf), axis=0).tolist())
            peak.append(float(np.max(np.abs(res.u_raw[:, :3]))))
        out["curves"][label] = {"max_dev_rad": dev, "max_u_raw": peak}
    unsat, sat = next(results), next(results)
    out["peaking"] = {
        "epsilon": small,
        "with_saturation": {"max_abs_u": float(np.max(np.abs(sat.u[:, :3]))),
                            "max_dev_rad": float(np.max(np.abs(_errors(sat) - e_d)[:, :3]))},
        "without_saturation": {"max_abs_u": float(np.max(np.abs(unsat.u[:, :3]))),
                               "max_dev_rad": float(np.max(np.abs(_errors(unsat) - e_d)[:, :3]))},
    }
    out["slopes"] = {label: _slopes(np.array(epsilons), np.array(c["max_dev_rad"]))
                     for label, c in out["curves"].items()}
    return out


def _slopes(eps: np.ndarray, dev: np.ndarray) -> list[dict[str, float]]:
    """Per joint: log-log slope over the epsilons where the deviation still falls, and where it stops."""
    result = []
    for j in range(dev.shape[1]):
        d = dev[:, j]
        best = int(np.argmin(d))
        sel = slice(0, best + 1)
        slope = float(np.polyfit(np.log(eps[sel]), np.log(d[sel]), 1)[0]) if best >= 1 else float("nan")
        result.append({"slope": slope, "stops_at_epsilon": float(eps[best]), "min_dev_rad": float(d[best])})
    return result


def plot(res: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = np.array(res["epsilons"])
    fig, ax = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    names = ("base_joint", "shoulder_joint", "arm_joint")
    for j in range(3):
        for label, style in (("quantised", "o-"), ("exact_encoder", "s--")):
            dev = np.array(res["curves"][label]["max_dev_rad"])[:, j]
            sl = res["slopes"][label][j]["slope"]
            ax[j].loglog(eps, dev, style, label=f"{label} (slope {sl:.2f})")
        ax[j].loglog(eps, dev[0] * (eps / eps[0]), "k:", lw=0.8, label="slope 1")
        ax[j].set(title=names[j], xlabel="epsilon")
        ax[j].legend(fontsize=7)
    ax[0].set_ylabel("max_t |e1(t, eps) - e1_d(t)| (rad)")
    fig.suptitle(f"Theorem 1 (iii): performance recovery, alpha = {res['alpha']:g}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="run_experiment --recovery", description=__doc__.splitlines()[0])
    ap.add_argument("--recovery", action="store_true")
    ap.add_argument("--alpha", type=float, default=10.0)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--out", type=Path, default=None)
    args, _rest = ap.parse_known_args(argv)
    out = args.out or Path("runs") / f"recovery_{dt.datetime.now(dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')}"
    out.mkdir(parents=True, exist_ok=True)
    res = sweep(alpha=args.alpha, seconds=args.duration)
    (out / "recovery.json").write_text(json.dumps(res, indent=2))
    plot(res, out / "recovery.png")
    print(f"Theorem 1 (iii) performance recovery, alpha = {args.alpha:g}, {args.duration:g} s, disturbance on")
    print("  epsilon   " + "  ".join(f"{e:>8g}" for e in res["epsilons"]))
    for label, curve in res["curves"].items():
        for j, name in enumerate(("base", "shoulder", "elbow")):
            vals = [row[j] for row in curve["max_dev_rad"]]
            print(f"  {label[:9]:<9} {name:<8} " + "  ".join(f"{v:8.2e}" for v in vals))
    for label, slopes in res["slopes"].items():
        for name, s in zip(("base", "shoulder", "elbow"), slopes, strict=True):
            print(f"  {label}: {name} slope {s['slope']:.2f}, recovery stops at eps = {s['stops_at_epsilon']:g} "
                  f"(min deviation {s['min_dev_rad']:.2e} rad)")
    pk = res["peaking"]
    print(f"  peaking at eps = {pk['epsilon']:g}: max |u| {pk['without_saturation']['max_abs_u']:.1f} without "
          f"eq. 19, {pk['with_saturation']['max_abs_u']:.1f} with it; max deviation "
          f"{pk['without_saturation']['max_dev_rad']:.2e} vs {pk['with_saturation']['max_dev_rad']:.2e} rad")
    print(f"figure: {out / 'recovery.png'}\ndata:   {out / 'recovery.json'}")
    return 0
