"""Baselines in batch mode, the fairness figures, the recovery sweep, the position servo."""



import numpy as np
import pytest
from conftest import REPO

from ehgo_control.analysis.loop_figures import figures
from ehgo_control.control.baselines import DEFAULT_PID, PidController, PidGains
from ehgo_control.control.batch import run_batch
from ehgo_control.control.computed_torque import ComputedTorque
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.gains import DEFAULT_MU, DEFAULT_SATURATION, GainError, JointGains
from ehgo_control.control.reference import paper_circle
from ehgo_control.experiment.studies.recovery import _slopes, sweep
from qarm_sim.disturbance import Disturbance
from qarm_sim.position_mode import PositionServo
from qarm_sim.twin import QArmTwin, TwinConfig

SAT = DEFAULT_SATURATION
DIST = Disturbance(amplitude=[1.0, 1.0, 1.0, 0.0], enabled=[True, True, True, False])


def ehgo_gains():
    return [JointGains(30, 30, 1 / 150, 3, 3, 1, m, s) for m, s in zip(DEFAULT_MU, SAT, strict=True)]


def circle_error(make, seconds=4.0):
    twin = QArmTwin(TwinConfig(disturbance=DIST))
    ctl = make(twin)
    res = run_batch(twin, ctl, paper_circle(), seconds)
    return np.max(np.abs(res.q - res.r)[res.t >= 2.0][:, :3], axis=0)


def test_ehgo_beats_its_own_law_without_sigma_hat():
    ehgo = circle_error(lambda tw: EhgoController(ehgo_gains(), hold="foh"))
    nosig = circle_error(lambda tw: EhgoController(ehgo_gains(), hold="foh", mode="no_sigma"))
    assert np.all(ehgo < 0.003)
    assert np.all(nosig > 2 * ehgo)


def test_pid_with_feed_forward_tracks_the_circle():
    pid = circle_error(lambda tw: PidController(
        [PidGains.for_bandwidth(30, 150, m, s) for m, s in zip(DEFAULT_MU, SAT, strict=True)]))
    assert np.all(pid < 0.01)


def test_computed_torque_oracle_is_an_upper_bound():
    ct = circle_error(lambda tw: ComputedTorque(tw, ehgo_gains(), tw.config.xi, DIST))
    ehgo = circle_error(lambda tw: EhgoController(ehgo_gains(), hold="foh"))
    assert np.all(ct < 0.002)
    assert np.all(ct <= ehgo)


def test_pid_validation_names_the_gain():
    with pytest.raises(GainError, match=r"shoulder_joint\.pid\.ki"):
        PidGains(kp=1.0, ki=100.0, kd=1.0, filter_rad_s=100.0, mu=0.5, saturation=10).validated("shoulder_joint")


def test_pid_and_ehgo_are_tuned_to_the_same_bandwidth_and_noise_sensitivity():
    mu = DEFAULT_MU[1]
    e = figures(lambda: EhgoController([JointGains(30, 30, 1 / 150, 3, 3, 1, mu, 1e9)], hold="foh"), mu)
    p = figures(lambda: PidController([PidGains(DEFAULT_PID.kp, DEFAULT_PID.ki, DEFAULT_PID.kd,
                                                DEFAULT_PID.filter_rad_s, mu, 1e9)]), mu)
    assert p["bandwidth_rad_s"] == pytest.approx(e["bandwidth_rad_s"], rel=0.1)
    assert p["noise_u_per_rad"] == pytest.approx(e["noise_u_per_rad"], rel=0.15)
    paper = figures(lambda: EhgoController([JointGains(1.5, 3, 0.075, 15, 3, 15, mu, 1e9)], hold="foh"), mu)
    assert paper["bandwidth_rad_s"] < 0.3 * e["bandwidth_rad_s"]


def test_recovery_error_falls_like_epsilon():
    res = sweep(alpha=10.0, seconds=2.0, epsilons=(0.04, 0.02, 0.01))
    dev = np.array(res["curves"]["exact_encoder"]["max_dev_rad"])
    assert np.all(np.diff(dev[:, :2], axis=0) < 0)  # base and shoulder improve at every step
    for s in res["slopes"]["exact_encoder"][:2]:
        assert 0.6 < s["slope"] < 1.6
    assert res["peaking"]["without_saturation"]["max_abs_u"] >= res["peaking"]["with_saturation"]["max_abs_u"]


def test_without_eq_19_the_smallest_epsilon_peaks_at_47_as_design_md_says():
    """docs/design.md (Theorem 1, saturation): |u| = 47 at eps = 0.002 without eq. 19, within S with it."""
    pk = sweep(alpha=10.0, seconds=2.0, epsilons=(0.002,))["peaking"]
    assert round(pk["without_saturation"]["max_abs_u"]) == 47
    assert pk["with_saturation"]["max_abs_u"] <= max(DEFAULT_SATURATION)


def test_slope_fit_stops_where_the_error_turns():
    eps = np.array([0.1, 0.05, 0.02, 0.01])
    dev = np.array([[1e-1], [5e-2], [2e-2], [5e-2]])
    s = _slopes(eps, dev)[0]
    assert s["stops_at_epsilon"] == 0.02
    assert s["slope"] == pytest.approx(1.0, abs=0.05)


def test_position_servo_respects_its_profile():
    servo = PositionServo(1, profile_velocity=1.5708, profile_acceleration=1.0472)
    servo.reset(np.zeros(1))
    servo.set_goal(np.array([1.0]))
    vel, pos = [], []
    for _ in range(2000):
        servo.duty(np.zeros(1), np.zeros(1), 0.002)
        vel.append(servo.vel[0])
        pos.append(servo.pos[0])
    assert max(vel) <= 1.5708 + 1e-9
    assert np.max(np.abs(np.diff(vel))) <= 2 * 1.0472 * 0.002  # at most the final settling step
    assert pos[-1] == pytest.approx(1.0)


def test_position_mode_follows_a_step_on_the_twin():
    twin = QArmTwin(TwinConfig(modes=["position"] * 4))
    twin.set_position_goal(np.array([0.3, 0.2, -0.2, 0.5]))
    for _ in range(2500):
        twin.step()
    assert np.allclose(twin.q, [0.3, 0.2, -0.2, 0.5], atol=0.03)


def test_the_paper_s_gains_with_mu_ten_times():
    """docs/design.md's figures for config/ehgo_paper_mu10.yaml under the paper's disturbance."""
    from ehgo_control import scenarios
    from ehgo_control.control.gain_files import controller_values
    from ehgo_control.experiment.studies import monte_carlo as mc

    values = controller_values(str(REPO / "config" / "ehgo_paper_mu10.yaml"))
    scores, _ = mc.run_chunk("ehgo", values, [scenarios.load("disturbance").sim], 10.0, 2.0, {})
    assert [round(v, 3) for v in scores[0]["joint_error_max_rad"]] == [0.011, 0.007, 0.019]
    assert round(1000 * scores[0]["ee_error_max_m"], 1) == 7.4
    paper = mc.run_chunk("ehgo", controller_values("paper"), [scenarios.load("disturbance").sim], 10.0, 2.0, {})[0]
    assert paper[0]["ee_error_max_m"] > 5 * scores[0]["ee_error_max_m"]  # mu is what makes the difference
