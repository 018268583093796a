"""Kinematics of the 7-DOF SRS arm from Python: (f) FK(IK(pose)) = pose, joint limits hold."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import iaac

ARM = iaac.SrsArm()
LOWER, UPPER = ARM.limits


def rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the small rotation between two rotation matrices: |vee(skew(Raᵀ Rb))| is
    sin θ, which (unlike arccos of the trace) keeps full precision near θ = 0."""
    r = a[:3, :3].T @ b[:3, :3]
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2
    return float(np.arcsin(min(1.0, np.linalg.norm(w))))


@settings(max_examples=300, deadline=None)
@given(
    u=st.lists(st.floats(0.02, 0.98), min_size=7, max_size=7),
    d=st.lists(st.floats(-0.1, 0.1), min_size=7, max_size=7),
)
def test_forward_of_inverse_returns_the_pose_within_limits(u, d):
    q = LOWER + np.array(u) * (UPPER - LOWER)  # a reachable pose: the FK of joints inside limits
    target = ARM.forward(q)
    current = np.clip(q + np.array(d), LOWER, UPPER)
    sol = ARM.inverse(target, current)
    reached = ARM.forward(sol)
    assert np.max(np.abs(reached[:3, 3] - target[:3, 3])) <= 1e-9
    assert rotation_error(reached, target) <= 1e-9
    assert np.all(sol >= LOWER - 1e-12) and np.all(sol <= UPPER + 1e-12)


def test_paper_pose_points_the_flange_down():
    pose = ARM.forward(iaac.SrsArm.paper_pose())
    np.testing.assert_allclose(pose[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    assert ARM.reach == pytest.approx(0.8)


def test_small_cartesian_steps_give_small_joint_steps():
    """What a 1 kHz cycle relies on: following a line 0.1 mm per cycle moves joints smoothly."""
    q = iaac.SrsArm.paper_pose()
    pose = ARM.forward(q)
    for _ in range(200):
        pose = pose.copy()
        pose[0, 3] += 1e-4
        nq = ARM.inverse(pose, q)
        assert np.max(np.abs(nq - q)) < 5e-3
        q = nq


def test_jacobian_matches_finite_differences():
    q = iaac.SrsArm.paper_pose() + 0.05
    jac = ARM.jacobian(q)
    eps = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        dp = (ARM.forward(q + dq)[:3, 3] - ARM.forward(q - dq)[:3, 3]) / (2 * eps)
        np.testing.assert_allclose(jac[:3, i], dp, atol=1e-7)


def test_unreachable_and_malformed_targets_are_refused():
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.5]
    with pytest.raises(ValueError, match="out of reach"):
        ARM.inverse(far, iaac.SrsArm.paper_pose())
    skew = np.eye(4)
    skew[0, 1] = 0.5
    with pytest.raises(ValueError, match="orthonormal"):
        ARM.inverse(skew, iaac.SrsArm.paper_pose())
    with pytest.raises(ValueError, match=r"q.*\(7,\)"):
        ARM.forward(np.zeros(6))
    with pytest.raises(ValueError, match="shoulder_to_elbow"):
        iaac.SrsArm(shoulder_to_elbow=0.0)
