"""The model-assisted EHGO (Freidovich & Khalil 2008): its identified nominal model and its controller mode."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ehgo_control.control.batch import run_batch, sampled_circle
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.controllers import make_controller, nominal_path
from ehgo_control.control.gain_files import controller_values
from ehgo_control.control.gains import DEFAULT_GAINS
from ehgo_control.control.nominal import BASIS, NominalModel, basis, fit, load
from ehgo_control.control.reference import Reference
from ehgo_control.experiment.studies import identify
from qarm_sim.kinematics import tool_points
from qarm_sim.specs import ARM_JOINTS
from qarm_sim.twin import QArmTwin

MU = np.array([g.mu for g in DEFAULT_GAINS])


def test_the_fit_recovers_a_known_model_from_angles_and_commands_alone():
    """Synthetic arm qdd = b u + theta basis(q) + c qd: sampled angles and commands give b and theta back."""
    period = 0.002
    t = np.arange(0.0, 30.0, period)
    w = np.array([0.7, 1.1, 1.3, 1.7])
    y = np.column_stack([np.sin(wk * t + k) for k, wk in enumerate(w)]) * np.array([1.0, 0.8, 0.6, 0.5])
    qd = np.gradient(y, period, axis=0)
    qdd = -(w**2) * y
    b = np.array([2.0, 1.5, 3.0, 4.0])
    theta = np.array([[0.0] * 5, [0.3, -9.0, 1.0, -2.0, 0.5], [-0.2, 0.0, 0.0, -6.0, 1.5], [0.0] * 5])
    u = (qdd - basis(y) @ theta.T + 0.4 * qd) / b
    res = fit(y, u, period, MU)
    np.testing.assert_allclose(res.model.b, b, rtol=2e-3)
    np.testing.assert_allclose(np.array(res.model.theta), theta, atol=2e-2)
    assert (res.r2 > 0.999).all()


def test_a_model_without_gravity_and_with_the_gains_mu_is_the_paper_s_ehgo():
    """mode model with phi0 = 0 and b = 1 / mu steps exactly as mode ehgo."""
    zero = NominalModel(tuple(1.0 / MU), tuple((0.0,) * len(BASIS) for _ in MU))
    a, m = EhgoController(DEFAULT_GAINS, "foh"), EhgoController(DEFAULT_GAINS, "foh", mode="model", nominal=zero)
    ref = Reference.hold([0.1, 0.2, 0.3, 0.0])
    for k in range(50):
        y = [0.01 * k, 0.02, -0.01 * k, 0.0]
        sa, sm = a.step(k * 2_000_000, y, ref), m.step(k * 2_000_000, y, ref)
        np.testing.assert_array_equal(sa.u, sm.u)
        np.testing.assert_array_equal(sa.sigma, sm.sigma)


def test_the_mode_refuses_a_missing_or_malformed_model(tmp_path):
    with pytest.raises(ValueError, match="needs a nominal model"):
        EhgoController(DEFAULT_GAINS, mode="model")
    bad = tmp_path / "m.yaml"
    bad.write_text(yaml.safe_dump({"b": [1.0, 1.0, -1.0, 1.0], "theta": [[0.0] * 5] * 4}))
    with pytest.raises(ValueError, match="b must be finite and > 0"):
        load(bad)
    bad.write_text(yaml.safe_dump({"b": [1.0] * 4, "theta": [[0.0] * 3] * 4}))
    with pytest.raises(ValueError, match="theta must be 4 rows of 5"):
        load(bad)
    with pytest.raises(ValueError, match="nominal model"):
        make_controller("model", {**controller_values("tuned"), "nominal_model": str(tmp_path / "none.yaml")})


def test_identified_on_the_twin_the_model_holds_its_gravity_and_tracks_closer(tmp_path):
    """scripts/identify on the twin's excitation (angles and commands only): the input gain it finds is the
    twin's to 15 %, the gravity to under half its size on the shoulder and the elbow; with it the
    observer's sigma_hat is smaller and the tool tracks the circle closer at the same effort."""
    out = tmp_path / "model.yaml"
    assert identify.main(["--seconds", "40", "--out", str(out)]) == 0
    model = load(out)
    err = yaml.safe_load(out.read_text())["error_against_the_twin"]
    for k in range(len(ARM_JOINTS)):
        assert abs(err["b_error_pct"][k]) < 15.0, (ARM_JOINTS[k], err)
    for k in (1, 2):  # shoulder, elbow: where gravity acts
        assert err["gravity_error_rms"][k] < 0.45 * err["gravity_rms"][k], (ARM_JOINTS[k], err)
    values = {**controller_values("tuned"), "nominal_model": str(out)}
    for j in ARM_JOINTS[:3]:  # a slower observer, where the model has room to help
        values[f"{j}.epsilon"] = 2.0 * float(values[f"{j}.epsilon"])
    cfg = QArmTwin().config
    circle = sampled_circle(cfg.period_ns, round(8.0 * cfg.control_rate_hz))
    runs = {mode: run_batch(QArmTwin(), make_controller(mode, values), circle, 8.0) for mode in ("ehgo", "model")}
    sel = runs["model"].t > 2.0
    tool = {m: np.linalg.norm(r.tool[sel] - tool_points(r.r)[sel], axis=1).max() for m, r in runs.items()}
    tv = {m: np.abs(np.diff(r.u[sel, :3], axis=0)).sum() for m, r in runs.items()}
    assert tool["model"] < tool["ehgo"] < 0.01, tool
    assert tv["model"] < 1.05 * tv["ehgo"], tv
    sig = {m: np.sqrt(np.mean(r.sigma_hat[sel, 1:3] ** 2)) for m, r in runs.items()}
    assert sig["model"] < sig["ehgo"], sig
    assert model.b[1] > 0


def test_the_shipped_model_is_the_identify_tool_s_output():
    path = nominal_path("")
    text = path.read_text()
    assert text.startswith("# The model-assisted EHGO's nominal model")
    model = load(path)
    assert len(model.b) == len(ARM_JOINTS)


def test_with_friction_the_fit_recovers_the_viscous_and_coulomb_terms():
    """Synthetic arm qdd = b u + theta basis(q) - c_v qd - c_c tanh(qd / 0.05): fit(friction=True) gives the
    friction's accelerations back, and the model's friction(v) is that acceleration at any speed."""
    period = 0.002
    t = np.arange(0.0, 30.0, period)
    w = np.array([0.7, 1.1, 1.3, 1.7])
    y = np.column_stack([np.sin(wk * t + k) for k, wk in enumerate(w)]) * np.array([1.0, 0.8, 0.6, 0.5])
    qd = np.column_stack([np.cos(wk * t + k) * wk for k, wk in enumerate(w)]) * np.array([1.0, 0.8, 0.6, 0.5])
    qdd = -(w**2) * y
    b = np.array([2.0, 1.5, 3.0, 4.0])
    viscous, coulomb = np.array([4.0, 6.0, 9.0, 2.0]), np.array([0.3, 1.0, 2.5, 0.2])
    theta = np.array([[0.0] * 5, [0.3, -9.0, 1.0, -2.0, 0.5], [-0.2, 0.0, 0.0, -6.0, 1.5], [0.0] * 5])
    friction = -(viscous * qd + coulomb * np.tanh(qd / 0.05))
    u = (qdd - basis(y) @ theta.T - friction) / b
    plain, res = fit(y, u, period, MU), fit(y, u, period, MU, friction=True)
    assert not plain.model.has_friction and res.model.has_friction
    np.testing.assert_allclose(res.model.viscous, viscous, rtol=1e-2)
    np.testing.assert_allclose(res.model.coulomb, coulomb, rtol=3e-2)
    np.testing.assert_allclose(res.model.b, b, rtol=2e-3)
    v = np.array([0.3, -0.02, 0.0, -1.0])
    np.testing.assert_allclose(res.model.friction(v), -(viscous * v + coulomb * np.tanh(v / 0.05)), rtol=3e-2)
    assert (res.mismatch_rms < 0.05 * plain.mismatch_rms).all()
    again = NominalModel.from_dict(res.model.to_dict())
    assert again == res.model


def test_a_friction_model_of_the_wrong_size_is_refused(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump({"b": [1.0] * 4, "theta": [[0.0] * 5] * 4, "viscous": [1.0] * 4,
                                    "coulomb": [1.0] * 3}))
    with pytest.raises(ValueError, match="viscous and coulomb must be 4 finite values each"):
        load(path)
    with pytest.raises(ValueError, match="is for modes"):
        EhgoController(DEFAULT_GAINS, mode="ehgo", nominal=NominalModel(tuple(1.0 / MU), ((0.0,) * 5,) * 4))


def test_the_kalman_filter_on_an_empty_model_steps_as_the_plain_filter_and_takes_friction_at_the_reference():
    """mode kalman with a model of no gravity, no friction and the gains' mu is bit for bit mode kalman; with a
    Coulomb term alone its first command differs from the plain one by mu c tanh(r1d / 0.05), the feed-forward
    of the friction at the reference's speed (the observer starts at sigma_hat = 0)."""
    zero = NominalModel(tuple(1.0 / MU), ((0.0,) * len(BASIS),) * len(MU))
    c = np.array([0.2, 1.0, 3.0, 0.3])
    fric = NominalModel(tuple(1.0 / MU), ((0.0,) * len(BASIS),) * len(MU), "", (0.0,) * 4, tuple(c))
    plain = EhgoController(DEFAULT_GAINS, "foh", mode="kalman")
    empty = EhgoController(DEFAULT_GAINS, "foh", mode="kalman", nominal=zero)
    ref = Reference(np.array([0.1, 0.2, 0.3, 0.0]), np.array([0.04, -0.01, 0.5, 0.0]), np.zeros(4))
    for k in range(50):
        y = [0.01 * k, 0.02, -0.01 * k, 0.0]
        speed = [0.5, 0.0, -0.5, 0.0]
        sa, sm = plain.step(k * 2_000_000, y, ref, speed), empty.step(k * 2_000_000, y, ref, speed)
        np.testing.assert_array_equal(sa.u_raw, sm.u_raw)
        np.testing.assert_array_equal(sa.sigma, sm.sigma)
    first = EhgoController(DEFAULT_GAINS, "foh", mode="kalman").step(0, [0.0] * 4, ref, [0.0] * 4)
    with_f = EhgoController(DEFAULT_GAINS, "foh", mode="kalman", nominal=fric).step(0, [0.0] * 4, ref, [0.0] * 4)
    np.testing.assert_allclose(with_f.u_raw - first.u_raw, MU * c * np.tanh(ref.velocity / 0.05), rtol=1e-12)


def test_the_friction_model_identified_on_the_twin_is_the_twin_s_and_cuts_the_circle_s_error(tmp_path):
    """scripts/identify --friction: the Coulomb acceleration it finds on the shoulder and the elbow is the twin's
    ((M^-1)_kk frictionloss) to 30 %; with it as feed-forward the Kalman filter of config/robust.yaml and its
    PID track the nominal circle closer, at no more than 10 % more TV(u)."""
    out = tmp_path / "friction.yaml"
    assert identify.main(["--seconds", "40", "--friction", "--out", str(out)]) == 0
    model, err = load(out), yaml.safe_load(out.read_text())["error_against_the_twin"]
    for k in (1, 2):
        assert abs(model.coulomb[k] / err["coulomb_twin_mean"][k] - 1.0) < 0.3, (ARM_JOINTS[k], model.coulomb, err)
    cfg = QArmTwin().config
    circle = sampled_circle(cfg.period_ns, round(6.0 * cfg.control_rate_hz))
    base = {**controller_values("robust"), "kalman_nominal": False, "pid_nominal": False}
    informed = {"kalman_nominal": True, "pid_nominal": True, "nominal_model": str(out)}
    for mode in ("kalman", "pid"):
        runs = {k: run_batch(QArmTwin(), make_controller(mode, v), circle, 6.0)
                for k, v in (("plain", base), ("friction", {**base, **informed}))}
        sel = runs["plain"].t > 2.0
        tool = {k: np.linalg.norm(r.tool[sel] - tool_points(r.r)[sel], axis=1).max() for k, r in runs.items()}
        tv = {k: np.abs(np.diff(r.u[sel, :3], axis=0)).sum() for k, r in runs.items()}
        assert tool["friction"] < 0.7 * tool["plain"], (mode, tool)
        assert tv["friction"] < 1.1 * tv["plain"], (mode, tv)


def test_the_shipped_friction_model_is_the_identify_tool_s_output_and_found_by_its_name():
    path = nominal_path("nominal_friction.yaml")
    assert path.parent.name == "config" and path.read_text().startswith("# The model-assisted EHGO's nominal model")
    model = load(path)
    assert model.has_friction and len(model.coulomb) == len(ARM_JOINTS)
    assert isinstance(make_controller("kalman", {**controller_values("robust"), "kalman_nominal": True,
                                                 "nominal_model": "nominal_friction.yaml"}), EhgoController)
