"""Kinematics (Eqs. 1-7) checked by geometry and by finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from support import d_dtheta

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.errors import (
    ForwardKinematicsError,
    SingularPoseError,
    UnreachablePoseError,
)
from schonflies_env.robot.params import COND_LIMIT_WORKSPACE, HOME_POSE, RobotParams


def test_ik_satisfies_every_loop_closure(robot, poses):
    """Eq. 1/3: with theta = IK(X), every lower link has length l3."""
    pts = kin.arm_points(robot, poses)
    lengths = np.linalg.norm(pts["C"] - pts["B"], axis=-1)
    assert np.max(np.abs(lengths - robot.l3)) < 1e-12


def test_ik_is_the_elbow_out_branch(robot, poses):
    """The working branch keeps every elbow farther from the Z axis than its hinge."""
    pts = kin.arm_points(robot, poses)
    r_elbow = np.linalg.norm(pts["B"][..., :2], axis=-1)
    assert np.all(r_elbow > robot.l1)


def test_ik_fk_round_trip(robot, poses):
    th = kin.inverse_kinematics(robot, poses)
    guess = poses + np.array([0.01, -0.01, 0.01, 0.02])  # warm start nearby
    X = kin.forward_kinematics(robot, th, guess=guess)
    assert np.max(np.abs(X - poses)) <= 1e-10
    assert np.max(np.abs(kin.inverse_kinematics(robot, X) - th)) <= 1e-10


def test_jacobian_matches_finite_differences_of_fk(robot, poses):
    """J = J_X^-1 J_theta (Eq. 7) against central differences of FK, <= 1e-6 relative."""
    sample = poses[::7]
    th = kin.inverse_kinematics(robot, sample)
    J = kin.jacobian(robot, sample)
    Jfd = d_dtheta(lambda t: kin.forward_kinematics(robot, t, guess=sample), th)
    rel = np.abs(J - Jfd).max(axis=(1, 2)) / np.abs(J).max(axis=(1, 2))
    assert rel.max() <= 1e-6


def test_velocity_maps_are_inverse(robot, poses):
    rng = np.random.default_rng(1)
    Xd = rng.normal(size=poses.shape)
    thd = kin.joint_velocity(robot, poses, Xd)
    assert np.allclose(kin.task_velocity(robot, poses, thd), Xd, rtol=1e-10, atol=1e-12)


def test_jdot_thetadot_matches_finite_differences(robot, poses):
    """Xddot = J thetaddot + Jdot thetadot: along X(t) = X0 + t Xd (Xddot = 0),
    Jdot thetadot = -J d(thetadot)/dt, with thetadot(t) = J^-1(X(t)) Xd."""
    sample = poses[::9]
    rng = np.random.default_rng(2)
    Xd = rng.normal(size=sample.shape) * np.array([0.3, 0.3, 0.3, 1.0])
    h = 1e-5
    thd_p = kin.joint_velocity(robot, sample + h * Xd, Xd)
    thd_m = kin.joint_velocity(robot, sample - h * Xd, Xd)
    thdd = (thd_p - thd_m) / (2 * h)
    expected = -np.einsum("nij,nj->ni", kin.jacobian(robot, sample), thdd)
    got = dyn.jdot_thetadot(robot, sample, Xd)
    rel = np.abs(got - expected).max(axis=1) / np.abs(expected).max(axis=1)
    assert rel.max() <= 1e-6


def test_jacobians_of_eq6(robot, poses):
    """J_X rows are unit lower-link directions plus the psi column; J_theta is diagonal."""
    jx, jt = kin.jacobians(robot, poses)
    assert np.allclose(np.linalg.norm(jx[..., :3], axis=-1), 1.0, atol=1e-12)
    off = jt - np.einsum("nii->ni", jt)[..., None] * np.eye(4)
    assert np.all(off == 0.0)
    J = kin.jacobian(robot, poses)
    assert np.allclose(np.einsum("nij,njk->nik", jx, J), jt, atol=1e-12)


def test_workspace_is_well_conditioned(robot, poses):
    c = kin.conditioning(robot, poses)
    assert c.max() <= COND_LIMIT_WORKSPACE
    assert kin.conditioning(robot, HOME_POSE) <= COND_LIMIT_WORKSPACE


@pytest.mark.parametrize("z", [0.7, 0.75, 0.8])
def test_symmetric_pose_is_singular_and_says_so(robot, z):
    """At x = y = psi = 0 J_X has rank 3 (docs/geometry.md §Singularity): a named error,
    never NaN."""
    pose = np.array([0.0, 0.0, z, 0.0])
    jx, _ = kin.jacobians(robot, pose)
    assert np.linalg.matrix_rank(jx, tol=1e-9) == 3
    with pytest.raises(SingularPoseError, match="singular"):
        kin.jacobian(robot, pose)
    from schonflies_env.robot import dynamics as dyn

    with pytest.raises(SingularPoseError):
        dyn.mass_matrix(robot, pose)
    assert kin.conditioning(robot, pose) > 1e8


def test_conditioning_grows_toward_the_singularity(robot):
    psis = np.array([0.9, 0.5, 0.2, 0.05])
    c = kin.conditioning(robot, np.column_stack([np.zeros(4), np.zeros(4), np.full(4, 0.75),
                                                 psis]))
    assert np.all(np.diff(c) > 0)


def test_unreachable_pose_raises(robot):
    with pytest.raises(UnreachablePoseError, match="out of reach"):
        kin.inverse_kinematics(robot, [0.0, 0.0, 1.5, 0.9])
    with pytest.raises(UnreachablePoseError):
        kin.inverse_kinematics(robot, [[0.0, 0.0, 0.75, 0.9], [0.9, 0.0, 0.2, 0.9]])


def test_fk_failure_is_named(robot):
    th = kin.inverse_kinematics(robot, HOME_POSE)
    with pytest.raises(ForwardKinematicsError):
        kin.forward_kinematics(robot, th, guess=HOME_POSE + 0.3, max_iter=1)


@pytest.mark.parametrize("bad", [[0.0, 0.0, np.nan, 0.9], [0.0, 0.0, 0.75], [[np.inf] * 4]])
def test_bad_pose_input(robot, bad):
    with pytest.raises(ValueError):
        kin.inverse_kinematics(robot, bad)


def test_batch_shapes_are_kept(robot, poses):
    X = poses[:24].reshape(2, 3, 4, 4)
    assert kin.inverse_kinematics(robot, X).shape == (2, 3, 4, 4)
    assert kin.jacobian(robot, X).shape == (2, 3, 4, 4, 4)
    assert kin.conditioning(robot, X).shape == (2, 3, 4)


def test_other_geometry_still_closes(poses):
    """The kernels read the geometry from the parameters, not from constants."""
    p = RobotParams(l1=0.22, l2=0.32, l3=0.78, l4=0.1, l5=0.12)
    X = poses[:20]
    pts = kin.arm_points(p, X)
    assert np.allclose(np.linalg.norm(pts["C"] - pts["B"], axis=-1), p.l3, atol=1e-12)
