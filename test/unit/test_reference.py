"""References: analytic derivatives against finite differences, the smooth start, refusals."""

import numpy as np
import pytest

from ehgo_control.control.reference import (
    CartesianReference,
    CirclePath,
    JointSinusoid,
    SampledReference,
    SmoothStart,
    paper_circle,
)
from qarm_sim import kinematics
from qarm_sim.kinematics import WorkspaceError


def check_derivatives(ref, times, h=1e-5, tol=1e-6):
    for t in times:
        r, rp, rm = ref(t), ref(t + h), ref(t - h)
        assert np.allclose((rp.position - rm.position) / (2 * h), r.velocity, atol=tol)
        assert np.allclose((rp.velocity - rm.velocity) / (2 * h), r.acceleration, atol=tol * 10)


def test_circle_reference_derivatives_are_analytic():
    ref = CartesianReference(CirclePath(), seed=[0, 0, 0])
    check_derivatives(ref, np.linspace(0.1, 7.9, 9))


def test_circle_is_the_papers_path_through_ik():
    path = CirclePath()
    ref = CartesianReference(path, seed=[0, 0, 0])
    for t in np.linspace(0, 8, 17):
        p = kinematics.forward(ref(t).position)
        assert p == pytest.approx([0.4 + 0.1 * np.sin(2 * np.pi * 0.125 * t),
                                   0.2 + 0.1 * np.cos(2 * np.pi * 0.125 * t), 0.20], abs=1e-9)


def test_smooth_start_has_no_step_and_respects_its_bounds():
    target = CartesianReference(CirclePath(), seed=[0, 0, 0])
    start = SmoothStart(target, q0=[0, 0, 0, 0], v_max=1.0, a_max=1.5)
    r0 = start(0.0)
    assert np.allclose(r0.position, 0.0) and np.allclose(r0.velocity, 0.0) and np.allclose(r0.acceleration, 0.0)
    check_derivatives(start, np.linspace(0.05, start.duration + 0.5, 15))
    # The blend's own part (r = (1 - s) q0 + s r_path: the terms in s' and s'') keeps within the bounds,
    # and the duration is the shortest that does: one of the two bounds is reached.
    own_v, own_a = [], []
    for t in np.linspace(0.01, start.duration - 0.01, 400):
        ref, r = target(t), start(t)
        diff = ref.position - start.q0
        k = int(np.argmax(np.abs(diff)))
        s = (r.position[k] - start.q0[k]) / diff[k]
        v = r.velocity - s * ref.velocity
        sd = v[k] / diff[k]
        own_v.append(np.max(np.abs(v)))
        own_a.append(np.max(np.abs(r.acceleration - 2.0 * sd * ref.velocity - s * ref.acceleration)))
    assert max(own_v) <= 1.0 + 1e-6 and max(own_a) <= 1.5 * (1 + 1e-3)
    assert max(max(own_v) / 1.0, max(own_a) / 1.5) > 0.9
    assert start.duration < 2.0  # over before the analysis' 2 s transient
    assert np.allclose(start(start.duration + 0.1).position, target(start.duration + 0.1).position)


def test_joint_sinusoid_derivatives():
    ref = JointSinusoid([0.0, 0.1, 0.2, 0.0], [0.1, 0.2, 0.05, 0.0], [0.5, 1.0, 2.0, 0.0], [0.0, 1.0, 0.5, 0.0])
    check_derivatives(ref, np.linspace(0, 2, 7))


def test_a_point_outside_the_workspace_is_refused_with_the_point():
    with pytest.raises(WorkspaceError, match=r"circle at t = .* tool point \(0\.9000, 0\.3000"):
        CartesianReference(CirclePath(center_x=0.9), seed=[0, 0, 0])


def test_a_point_past_a_joint_limit_is_refused_with_the_limit():
    # Very low and close: reachable only with the elbow past +75 deg.
    with pytest.raises(WorkspaceError, match="past"):
        CartesianReference(CirclePath(center_x=0.15, center_y=0.0, radius=0.02, height=0.05), seed=[0, 0, 0])


def test_sampled_reference_returns_exactly_what_a_call_would():
    live = paper_circle()
    table = SampledReference(paper_circle(), 2_000_000, 600)
    for k in (0, 1, 299, 599, 600, 1000):
        t = (k * 2_000_000) * 1e-9
        a, b = live(t), table(t)
        assert np.array_equal(a.position, b.position) and np.array_equal(a.acceleration, b.acceleration), k
    off_grid = table(0.0031)  # between samples: computed, not looked up
    assert np.allclose(off_grid.position, live(0.0031).position)


def test_restart_tracks_the_ik_branch_from_the_first_seed_again():
    ref = CartesianReference(CirclePath(), [0, 0, 0])
    first = ref(0.0).position
    ref(3.0)
    ref.restart()
    assert np.array_equal(ref(0.0).position, first)
