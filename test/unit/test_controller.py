"""Backstepping law (11), saturation (19), gain validation, mu, and closed loops in batch."""

import math

import numpy as np
import pytest
import yaml
from conftest import REPO

from ehgo_control.control.backstepping import backstepping, saturate
from ehgo_control.control.batch import run_batch
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.gains import GainError, JointGains
from ehgo_control.control.reference import paper_circle
from ehgo_control.control.types import Reference
from qarm_sim import kinematics
from qarm_sim.specs import ARM_JOINTS
from qarm_sim.twin import QArmTwin

CONFIG = REPO / "config"


def load_gains(name):
    data = yaml.safe_load((CONFIG / name).read_text())["/**/ehgo_controller"]["ros__parameters"]
    return [JointGains.from_mapping(j, {g: data[f"{j}.{g}"] for g in (
        "alpha1", "alpha2", "epsilon", "gamma1", "gamma2", "gamma3", "mu", "saturation")}) for j in ARM_JOINTS], data


def test_law_is_eq_11():
    eta1, eta2, sigma, r1, r1d, r1dd, a1, a2, mu = 0.3, -0.2, 1.5, 0.1, 0.4, -0.7, 2.0, 3.0, 0.5
    out = backstepping(eta1, eta2, sigma, r1, r1d, r1dd, a1, a2, mu)
    e1 = eta1 - r1
    r2 = -a1 * e1 + r1d
    e2 = eta2 - r2
    r2d = -a1 * (eta2 - r1d) + r1dd
    assert out.e1 == pytest.approx(e1)
    assert out.e2 == pytest.approx(e2)
    assert out.u == pytest.approx(mu * (-a2 * e2 - e1 + r2d - sigma))


def test_saturation_is_eq_19():
    assert saturate(20.0, 15.0) == 15.0
    assert saturate(-20.0, 15.0) == -15.0
    assert saturate(3.0, 15.0) == 3.0
    assert saturate(1e9, math.inf) == 1e9


def test_observer_is_fed_the_saturated_command():
    g = JointGains(30, 30, 0.01, 3, 3, 1, 0.4, 0.5)
    ctl = EhgoController([g], hold="foh")
    ctl.step(0, [0.0], Reference.hold([1.0]))  # far from the reference: saturates
    out = ctl.step(2_000_000, [0.0], Reference.hold([1.0]))
    assert abs(out.u_raw[0]) > 0.5
    assert out.u[0] == pytest.approx(0.5)
    # The observer's eta2 moved as if 0.5 (not u_raw) had been applied: compare with a twin observer.
    from ehgo_control.control.observer import Ehgo

    ref_obs = Ehgo(g, "foh")
    ref_obs.reset(0.0)
    ref_obs.propagate(2_000_000, 0.5, 0.0, 0.0)
    assert np.allclose(ctl.observers[0].x, ref_obs.x)


@pytest.mark.parametrize(
    ("change", "match"),
    [({"epsilon": 0.0}, "base_joint.epsilon must be > 0"),
     ({"alpha1": -1.0}, "base_joint.alpha1 must be > 0"),
     ({"mu": 0.0}, "base_joint.mu must be > 0"),
     ({"saturation": -2.0}, "base_joint.saturation must be > 0"),
     ({"gamma1": 0.0}, "base_joint.gamma1"),
     ({"gamma3": -1.0}, "base_joint.gamma3"),
     ({"gamma2": 0.5}, "not Hurwitz"),
     ({"alpha2": float("nan")}, "must be a number")],
)
def test_validation_names_joint_and_parameter(change, match):
    base = JointGains(1, 2, 0.075, 40, 20, 30, 0.38, 15)
    with pytest.raises(GainError, match=match):
        base.with_values(**change).validated("base_joint")


def test_paper_yaml_holds_the_papers_gains_exactly():
    gains, _ = load_gains("ehgo_paper.yaml")
    assert gains[0].as_dict() | {"mu": 0} == {"alpha1": 1, "alpha2": 2, "epsilon": 0.075, "gamma1": 40,
                                              "gamma2": 20, "gamma3": 30, "mu": 0, "saturation": 15}
    assert (gains[1].alpha1, gains[1].alpha2, gains[1].epsilon, gains[1].gamma) == (1.5, 3, 0.075, (15, 3, 15))
    assert (gains[2].alpha1, gains[2].alpha2, gains[2].epsilon, gains[2].gamma) == (2.75, 1.75, 0.1, (50, 10, 50))
    assert [g.saturation for g in gains[:3]] == [15, 15, 7]


def test_mu_in_the_configs_is_the_model_derivation():
    pose = np.append(kinematics.inverse([0.4, 0.2, 0.2]), 0.0)
    derived = 1.0 / QArmTwin().input_gain(pose)
    for name in ("ehgo_paper.yaml", "ehgo_tuned.yaml"):
        gains, _ = load_gains(name)
        assert [g.mu for g in gains] == pytest.approx(derived, rel=2e-3)


def test_closed_loop_on_a_double_integrator_decays_at_the_rate_of_eq_15():
    # Plant qdd = u/mu + sigma(t), true state errors e1 = q - r, e2 = qd - r2.
    # With a fast observer, V = (e1^2 + e2^2)/2 decays at least like exp(-2 min(alpha) t).
    a1, a2, mu, h = 2.0, 3.0, 0.5, 0.001
    g = JointGains(a1, a2, 0.002, 3, 3, 1, mu, 1e6)
    ctl = EhgoController([g], hold="foh")
    q, qd = 0.3, 0.0
    ts, es = [], []
    for k in range(4000):
        t = k * h
        out = ctl.step(k * 1_000_000, [q], Reference.hold([0.0]))
        u = out.u[0]
        e1 = q
        e2 = qd + a1 * e1
        ts.append(t)
        es.append(math.hypot(e1, e2))
        for _ in range(10):
            acc = u / mu + 2.0 * math.sin(1.5 * (t + 0.0))
            q += qd * h / 10 + 0.5 * acc * (h / 10) ** 2
            qd += acc * h / 10
    ts, es = np.array(ts), np.array(es)
    after = ts > 0.1  # past the observer's transient (1/eps = 500 rad/s)
    bound = es[after][0] * np.exp(-min(a1, a2) * (ts[after] - ts[after][0]))
    # Floor: the O(eps) sigma error eps g2/g3 |sigma_dot| = 0.018 drives |e| to about 0.004.
    floor = 0.006
    assert np.all(es[after] <= 1.05 * bound + floor)
    assert es[-1] < 0.01 * es[0] + floor
    assert np.any(bound > 10 * floor)  # the check bites: the bound starts well above the floor


def circle_run(gains, seconds=4.0):
    twin = QArmTwin()
    ctl = EhgoController(gains, hold="foh")
    ref = paper_circle()
    res = run_batch(twin, ctl, ref, seconds)
    sel = res.t >= 2.0
    err = np.max(np.abs(res.q - res.r)[sel][:, :3], axis=0)
    sat = np.mean(np.abs(res.u_raw - res.u)[sel] > 1e-12)
    return err, sat


def test_a_mu_wrong_by_a_factor_of_two():
    # The EHGO absorbs an input-gain error into sigma_hat: 1/mu_used - 1/mu_true enters sigma.
    # Half the mu: still tracks. Twice the mu: the loop gain doubles, sigma_hat's quantisation
    # noise is amplified into the command, which starts to hit the saturation of eq. 19, but the
    # tracking stays within the paper's 0.01 rad.
    gains, _ = load_gains("ehgo_tuned.yaml")
    err1, sat1 = circle_run(gains)
    err_half, sat_half = circle_run([g.with_values(mu=g.mu / 2) for g in gains])
    err_two, sat_two = circle_run([g.with_values(mu=g.mu * 2) for g in gains])
    assert np.all(err1 < 0.003)
    assert np.all(err_half < 0.006)
    assert np.all(err_two < 0.01)
    assert sat1 == 0.0
    assert sat_half == 0.0
    assert sat_two > sat1


def test_time_going_backwards_restarts_the_observer_and_a_gap_is_propagated():
    g = JointGains(30, 30, 0.01, 3, 3, 1, 0.4, 15)
    ctl = EhgoController([g], hold="foh")
    u0 = ctl.step(0, [0.0], Reference.hold([0.0])).u[0]
    u1 = ctl.step(2_000_000, [0.001], Reference.hold([0.0])).u[0]
    out = ctl.step(10_000_000, [0.005], Reference.hold([0.0]))  # three samples dropped: one 8 ms gap
    assert not out.restarted
    from ehgo_control.control.observer import Ehgo

    # The state after the gap is the exact propagation over 8 ms with the u that was applied...
    ref = Ehgo(g, hold="foh")
    ref.reset(0.0)
    ref.propagate(2_000_000, float(u0), 0.0, 0.001)
    ref.propagate(8_000_000, float(u1), 0.001, 0.005)
    np.testing.assert_allclose([out.eta1[0], out.eta2[0], out.sigma[0]], ref.x, rtol=1e-12, atol=1e-15)
    # ... which (exact discretisation, first-order hold) is also four 2 ms periods through the
    # interpolated y, and not one period, as a controller that ignored the gap would take it.
    four, one = Ehgo(g, hold="foh"), Ehgo(g, hold="foh")
    for obs in (four, one):
        obs.reset(0.0)
        obs.propagate(2_000_000, float(u0), 0.0, 0.001)
    for k in range(4):
        four.propagate(2_000_000, float(u1), 0.001 + 0.001 * k, 0.002 + 0.001 * k)
    one.propagate(2_000_000, float(u1), 0.001, 0.005)
    np.testing.assert_allclose(four.x, ref.x, rtol=1e-9, atol=1e-12)
    assert abs(one.x[1] - out.eta2[0]) > 0.1
    back = ctl.step(4_000_000, [0.2], Reference.hold([0.0]))  # a sim reset
    assert back.restarted
    assert back.eta1[0] == pytest.approx(0.2) and back.eta2[0] == 0.0 and back.sigma[0] == 0.0
    assert ctl.step(4_000_000, [0.3], Reference.hold([0.0])) is back  # a repeated stamp changes nothing


def test_the_states_a_gap_bridged_are_counted_in_periods():
    from ehgo_control.control.controller import MAX_GAP_NS, bridged_states

    assert bridged_states(2_000_000, 2_000_000) == 0  # the next state: nothing missing
    assert bridged_states(8_000_000, 2_000_000) == 3  # three lost between
    assert bridged_states(8_100_000, 2_000_000) == 3  # a stamp a little off the grid (a real arm's)
    assert bridged_states(0, 2_000_000) == 0 and bridged_states(-2_000_000, 2_000_000) == 0
    assert bridged_states(MAX_GAP_NS + 1, 2_000_000) == 0  # a restart, not a bridge
