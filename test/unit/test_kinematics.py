"""QArm kinematics against Quanser's formula, MuJoCo, and finite differences."""

import math

import mujoco
import numpy as np
import pytest

from qarm_sim import kinematics
from qarm_sim.models import model_path
from qarm_sim.specs import JOINT_LOWER, JOINT_UPPER


def quanser_fk(phi):
    # The FK notes' formula, written out independently of the module.
    b = math.atan2(0.05, 0.35)
    l2, l3 = math.hypot(0.35, 0.05), 0.40
    t1, t2, t3 = phi[0], phi[1] + b - math.pi / 2, phi[2] - b
    rho = l2 * math.cos(t2) - l3 * math.sin(t2 + t3)
    return np.array([math.cos(t1) * rho, math.sin(t1) * rho, 0.14 - l2 * math.sin(t2) - l3 * math.cos(t2 + t3)])


def random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(np.array(JOINT_LOWER) * 0.9, np.array(JOINT_UPPER) * 0.9, size=(n, 4))


def test_home_pose_tool_point():
    assert np.allclose(kinematics.forward([0, 0, 0, 0]), [0.45, 0.0, 0.49], atol=1e-12)


def test_fk_matches_quanser_formula_and_mujoco():
    model = mujoco.MjModel.from_xml_path(str(model_path()))
    data = mujoco.MjData(model)
    for phi in random_poses(50):
        data.qpos[:4] = phi
        mujoco.mj_forward(model, data)
        assert np.allclose(kinematics.forward(phi), quanser_fk(phi), atol=1e-12)
        assert np.allclose(kinematics.forward(phi), data.site("tool").xpos, atol=1e-9)


def test_tool_points_is_forward_row_by_row():
    q = random_poses(200)
    assert np.allclose(kinematics.tool_points(q), [kinematics.forward(row) for row in q], atol=1e-15)
    assert np.allclose(kinematics.tool_points(q[:, :3]), kinematics.tool_points(q), atol=0)
    assert kinematics.tool_points(np.zeros((0, 4))).shape == (0, 3)


def test_wrist_does_not_move_tool_point():
    assert np.allclose(kinematics.forward([0.3, 0.2, 0.1, 0.0]), kinematics.forward([0.3, 0.2, 0.1, 1.5]))


def test_ik_round_trips_over_the_workspace():
    for phi in random_poses(200, seed=1):
        p = kinematics.forward(phi)
        sols = kinematics.inverse_all(p)
        assert 1 <= len(sols) <= 4
        for s in sols:
            assert np.allclose(kinematics.forward(s), p, atol=1e-9)
        assert any(np.allclose(s, phi[:3], atol=1e-7) for s in sols)
        best = kinematics.inverse(p, seed=phi[:3])
        assert np.allclose(best, phi[:3], atol=1e-7)


def test_structured_jacobian_solve_matches_a_dense_solve():
    rng = np.random.default_rng(5)
    for phi in random_poses(50, seed=3):
        jac = kinematics.jacobian(phi)
        if abs(np.linalg.det(jac)) < 1e-3:
            continue
        v = rng.normal(size=3)
        assert np.allclose(kinematics.solve_jacobian(phi, v), np.linalg.solve(jac, v), atol=1e-9)


def test_ik_refuses_unreachable_point():
    with pytest.raises(kinematics.WorkspaceError, match="outside the reachable workspace"):
        kinematics.inverse([2.0, 0.0, 0.3])


def test_jacobian_and_its_derivative_match_finite_differences():
    h = 1e-6
    for phi in random_poses(20, seed=2):
        jac = kinematics.jacobian(phi)
        for k in range(3):
            dp = np.zeros(4)
            dp[k] = h
            fd = (kinematics.forward(phi + dp) - kinematics.forward(phi - dp)) / (2 * h)
            assert np.allclose(jac[:, k], fd, atol=1e-7)
        qd = np.array([0.4, -0.3, 0.7, 0.0])
        jdot_fd = (kinematics.jacobian(phi + h * qd) - kinematics.jacobian(phi - h * qd)) / (2 * h)
        assert np.allclose(kinematics.jacobian_dot_qdot(phi, qd), jdot_fd @ qd[:3], atol=1e-6)
