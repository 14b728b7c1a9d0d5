"""`scripts/identify`: the nominal model of the model-assisted EHGO, identified from an excitation run.

From a recorded run (`--run RUN`: a real arm's or the twin's, any controller that moves the
shoulder and the elbow through their range), or, by default, from an excitation on the twin in
batch mode: the tuned EHGO tracking slow sinusoids of different frequencies on every joint, read
through the 12-bit encoders as the arm would be. The fit (control.nominal.fit) uses only what the
arm gives, angles and commands; on the twin its error is then checked against the twin's own
gravity and input gain (-(M^-1 G)(q) and d qdd / du on a grid of poses), which a real arm cannot do.
It writes runs/identify/nominal_model.yaml (or --out); the shipped config/nominal_model.yaml is its output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import yaml

from ehgo_control.control.batch import run_batch
from ehgo_control.control.controllers import NOMINAL_MODEL, make_controller
from ehgo_control.control.gain_files import controller_values
from ehgo_control.control.nominal import Fit, NominalModel, fit
from ehgo_control.control.reference import JointSinusoid
from qarm_ros.errors import UserError
from qarm_sim.specs import ARM_JOINTS
from qarm_sim.twin import QArmTwin, TwinConfig

# Sinusoids, a different frequency per joint (so that the regressors are not collinear), within the
# joints' limits, fast enough for accelerations of several rad/s^2; the EHGO tracks them closely, so
# the run sweeps the gravity's whole range.
EXCITATION = JointSinusoid(offset=(0.0, 0.1, -0.1, 0.0), amplitude=(1.0, 0.8, 0.6, 0.8),
                           frequency=(0.31, 0.43, 0.53, 0.67))


def excitation_run(seconds: float = 40.0, config: TwinConfig | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """(y, u, period) of the excitation on the twin in batch mode: the tuned EHGO tracking EXCITATION."""
    twin = QArmTwin(config or TwinConfig())
    res = run_batch(twin, make_controller("ehgo", controller_values("tuned")), EXCITATION, seconds)
    return res.y, res.u, twin.period_s


def run_samples(folder: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """(y, u, period) of a recorded run: its measured angles and the commands sent."""
    from ehgo_control.recording.bag_reader import load_run  # only for --run

    data = load_run(folder)
    return data.y, data.u, float(np.median(np.diff(data.t)))


def twin_truth(twin: QArmTwin, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The twin's own gravity acceleration -(M^-1 G)(q) at each pose, its input gain d qdd / du, and the
    acceleration of its Coulomb friction alone on each joint, (M^-1)_kk times the joint's frictionloss."""
    data = mujoco.MjData(twin.model)
    phi, b, coulomb = [], [], []
    loss = twin.model.dof_frictionloss[twin.dofs]
    for q in poses:
        data.qpos[:] = 0.0
        data.qpos[twin.dofs] = q
        mujoco.mj_forward(twin.model, data)
        full = np.zeros((twin.model.nv, twin.model.nv))
        mujoco.mj_fullM(twin.model, data, full)
        minv = np.linalg.inv(full[np.ix_(twin.dofs, twin.dofs)])
        phi.append(-minv @ data.qfrc_bias[twin.dofs])
        b.append(twin.input_gain(q))
        coulomb.append(np.diag(minv) * loss)
    return np.array(phi), np.array(b), np.array(coulomb)


def model_error(model: NominalModel, twin: QArmTwin, n: int = 200, seed: int = 0) -> dict[str, list[float]]:
    """The model against the twin on `n` random poses within the excitation's range: rms of phi0's error
    against the rms of the true gravity, and b's error in % against the twin's mean input gain."""
    rng = np.random.default_rng(seed)
    lo = np.asarray(EXCITATION.offset) - np.asarray(EXCITATION.amplitude)
    hi = np.asarray(EXCITATION.offset) + np.asarray(EXCITATION.amplitude)
    poses = rng.uniform(lo, hi, size=(n, len(ARM_JOINTS)))
    phi, b, coulomb = twin_truth(twin, poses)
    err = model.phi0(poses) - phi
    out = {"gravity_rms": np.sqrt(np.mean(phi**2, axis=0)).tolist(),
           "gravity_error_rms": np.sqrt(np.mean(err**2, axis=0)).tolist(),
           "b_twin_mean": b.mean(axis=0).tolist(),
           "b_error_pct": (100.0 * (np.asarray(model.b) / b.mean(axis=0) - 1.0)).tolist()}
    if model.has_friction:
        out["coulomb_twin_mean"] = coulomb.mean(axis=0).tolist()
    return out


def report(result: Fit, error: dict[str, list[float]] | None) -> str:
    """The fit per joint as a Markdown table."""
    head = "| joint | b (1/mu) | R^2 of u | sigma rms, configured mu | sigma rms, the model's | u's residual rms |"
    rows = [head, "|---|---|---|---|---|---|"]
    for k, j in enumerate(ARM_JOINTS):
        rows.append(f"| {j} | {result.model.b[k]:.3f} | {result.r2[k]:.3f} | {result.sigma_rms[k]:.2f} | "
                    f"{result.mismatch_rms[k]:.2f} | {result.residual_rms[k]:.2f} |")
    if error is not None:
        rows += ["", "| joint | twin's gravity rms (rad/s^2) | the model's error rms | b: twin's mean | b's error |",
                 "|---|---|---|---|---|"]
        for k, j in enumerate(ARM_JOINTS):
            rows.append(f"| {j} | {error['gravity_rms'][k]:.2f} | {error['gravity_error_rms'][k]:.2f} | "
                        f"{error['b_twin_mean'][k]:.3f} | {error['b_error_pct'][k]:+.1f} % |")
    m = result.model
    if m.has_friction:
        twin = error.get("coulomb_twin_mean") if error is not None else None
        rows += ["", "| joint | viscous (1/s) | Coulomb (rad/s^2) | twin's Coulomb, (M^-1)_kk frictionloss |",
                 "|---|---|---|---|"]
        for k, j in enumerate(ARM_JOINTS):
            rows.append(f"| {j} | {m.viscous[k]:.3f} | {m.coulomb[k]:.3f} | "
                        f"{'-' if twin is None else f'{twin[k]:.3f}'} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="identify", description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="a recorded run (folder or .mcap) to fit, not the twin's excitation")
    ap.add_argument("--seconds", type=float, default=40.0, help="the twin's excitation, sim seconds (default 40)")
    ap.add_argument("--friction", action="store_true",
                    help="keep the fitted viscous and Coulomb friction in the model (a feed-forward on the "
                         "reference's speed in the controllers; config/nominal_friction.yaml is so written)")
    ap.add_argument("--out", type=Path, default=Path("runs/identify") / NOMINAL_MODEL,
                    help=f"the model's file (default runs/identify/{NOMINAL_MODEL}; the shipped one is "
                         f"config/{NOMINAL_MODEL}; give it to the controller as -p nominal_model:=FILE)")
    args = ap.parse_args(argv)
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    mu = np.array([float(controller_values("tuned")[f"{j}.mu"]) for j in ARM_JOINTS])
    try:
        if args.run is not None:
            y, u, period = run_samples(args.run)
            source = f"least squares on the run {args.run}"
        else:
            y, u, period = excitation_run(args.seconds)
            source = f"least squares on {args.seconds:g} s of the twin's excitation (scripts/identify)"
        result = fit(y, u, period, mu, source=source, friction=args.friction)
        model = result.model
        NominalModel.from_dict(model.to_dict())  # refused here, not at the controller's start
    except (ValueError, OSError) as exc:
        raise UserError(f"identify: {exc}") from None
    error = model_error(model, QArmTwin()) if args.run is None else None
    print(report(result, error))
    record: dict[str, Any] = model.to_dict()
    record["fit"] = {"samples": result.samples, "r2": result.r2.tolist(), "sigma_rms": result.sigma_rms.tolist(),
                     "mismatch_rms": result.mismatch_rms.tolist()}
    if error is not None:
        record["error_against_the_twin"] = error
    out.write_text("# The model-assisted EHGO's nominal model (control.nominal), written by scripts/identify.\n"
                   + yaml.safe_dump(record, sort_keys=False))
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except UserError as exc:
        print(exc, file=sys.stderr)
        sys.exit(1)
