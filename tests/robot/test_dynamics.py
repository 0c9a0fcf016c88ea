"""Dynamics (Eqs. 8-16) checked by energy, gradients and the two independent code paths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support import d_dtheta

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.errors import ParameterError
from schonflies_env.robot.params import HOME_POSE, RobotParams


def potential_of_joints(robot, sample):
    """Theta -> U(FK(Theta)) (Eq. 9), FK warm-started at the sampled poses."""
    return lambda t: dyn.potential_energy(robot, kin.forward_kinematics(robot, t, guess=sample))


def test_mass_matrix_symmetric_positive_definite(robot, poses):
    M = dyn.mass_matrix(robot, poses)
    assert np.max(np.abs(M - np.swapaxes(M, -1, -2))) < 1e-12 * np.abs(M).max()
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 0.0
    # M >= I_a I: the arms' own inertia is a lower bound (Eq. 16).
    assert eig.min() >= robot.i_a * (1 - 1e-12)


def test_kinetic_energy_is_half_thetadot_M_thetadot(robot, poses):
    rng = np.random.default_rng(3)
    Xd = rng.normal(size=poses.shape)
    thd = kin.joint_velocity(robot, poses, Xd)
    M = dyn.mass_matrix(robot, poses)
    T_joint = 0.5 * np.einsum("ni,nij,nj->n", thd, M, thd)
    assert np.allclose(dyn.kinetic_energy(robot, poses, Xd), T_joint, rtol=1e-12)


def test_gravity_is_the_gradient_of_the_potential(robot, poses):
    """G = dU/dTheta (<= 1e-8), with U of Eq. 9 evaluated at FK(theta)."""
    sample = poses[::11]
    th = kin.inverse_kinematics(robot, sample)
    G = dyn.gravity_vector(robot, sample)
    Gfd = d_dtheta(potential_of_joints(robot, sample), th)
    assert np.max(np.abs(G - Gfd)) <= 1e-8 * max(1.0, np.abs(G).max())


def test_printed_sign_of_G_fails_the_gradient_check(robot, poses):
    """Eq. 16 prints G = -(G_a + J^T G_p): it is minus the gradient, off by 2|G|."""
    sample = poses[::11]
    th = kin.inverse_kinematics(robot, sample)
    printed = dyn.gravity_vector_as_printed(robot, sample)
    err = np.max(np.abs(printed - d_dtheta(potential_of_joints(robot, sample), th)))
    assert err > 0.5  # N m: far beyond any numerical error


def test_printed_sign_of_G_breaks_static_equilibrium(robot):
    """Holding tau = G keeps the robot at rest; the printed G lets it fall (Eq. 16)."""
    Xdd_ok, _ = dyn.forward_dynamics(robot, HOME_POSE, np.zeros(4),
                                     dyn.gravity_vector(robot, HOME_POSE))
    Xdd_bad, _ = dyn.forward_dynamics(robot, HOME_POSE, np.zeros(4),
                                      dyn.gravity_vector_as_printed(robot, HOME_POSE))
    assert np.abs(Xdd_ok).max() < 1e-12
    assert np.abs(Xdd_bad).max() > 1.0  # m/s^2 or rad/s^2


def test_inverse_of_forward_dynamics(robot, poses):
    """tau -> (task-space solve) -> thetaddot -> (joint-space Eq. 16) -> tau, <= 1e-9."""
    rng = np.random.default_rng(4)
    Xd = rng.normal(size=poses.shape) * 0.5
    tau = rng.normal(size=poses.shape) * 3.0
    W = rng.normal(size=poses.shape)
    _, thdd = dyn.forward_dynamics(robot, poses, Xd, tau, W)
    back = dyn.inverse_dynamics(robot, poses, Xd, thdd, W)
    assert np.max(np.abs(back - tau)) <= 1e-9


def test_forward_dynamics_task_and_joint_accelerations_agree(robot, poses):
    rng = np.random.default_rng(5)
    Xd = rng.normal(size=poses.shape) * 0.5
    tau = rng.normal(size=poses.shape)
    Xdd, thdd = dyn.forward_dynamics(robot, poses, Xd, tau)
    J = kin.jacobian(robot, poses)
    rebuilt = np.einsum("nij,nj->ni", J, thdd) + dyn.jdot_thetadot(robot, poses, Xd)
    assert np.allclose(rebuilt, Xdd, rtol=1e-9, atol=1e-9)


def test_coriolis_is_quadratic_in_velocity(robot, poses):
    rng = np.random.default_rng(6)
    Xd = rng.normal(size=poses.shape)
    c1 = dyn.coriolis_vector(robot, poses, Xd)
    c2 = dyn.coriolis_vector(robot, poses, 2.0 * Xd)
    assert np.allclose(c2, 4.0 * c1, rtol=1e-10, atol=1e-12)


def test_external_wrench_maps_by_minus_J_transpose(robot):
    """F = -J^T F_ext (Eq. 16): virtual work of the wrench equals -F . thetadot."""
    rng = np.random.default_rng(7)
    W = rng.normal(size=4)
    thd = rng.normal(size=4)
    F = dyn.external_torque(robot, HOME_POSE, W)
    Xd = kin.task_velocity(robot, HOME_POSE, thd)
    assert np.isclose(W @ Xd, -F @ thd, rtol=1e-12)


def test_joint_space_model_from_measured_joints(robot, poses):
    """What a controller evaluates: M, C thetadot, G from theta alone (FK warm start)."""
    sample = poses[::13]
    th = kin.inverse_kinematics(robot, sample)
    rng = np.random.default_rng(8)
    Xd = rng.normal(size=sample.shape)
    thd = kin.joint_velocity(robot, sample, Xd)
    out = dyn.joint_space_model(robot, th, thd, guess=sample + 0.01)
    assert np.allclose(out["pose"], sample, atol=1e-12)
    assert np.allclose(out["M"], dyn.mass_matrix(robot, sample), rtol=1e-10)
    assert np.allclose(out["coriolis"], dyn.coriolis_vector(robot, sample, Xd), rtol=1e-9,
                       atol=1e-12)
    assert np.allclose(out["gravity"], dyn.gravity_vector(robot, sample), rtol=1e-10)


@pytest.mark.parametrize("field", ["l1", "l2", "l3", "l4", "l5", "m_u", "m_l", "m_p", "i_pyy"])
def test_negative_or_zero_parameters_are_rejected(field):
    with pytest.raises(ParameterError, match=field):
        dataclasses.replace(RobotParams(), **{field: -0.1})
    with pytest.raises(ParameterError):
        dataclasses.replace(RobotParams(), **{field: 0.0})


def test_nonfinite_parameters_and_mass_scale_are_rejected():
    with pytest.raises(ParameterError):
        RobotParams(l2=float("nan"))
    with pytest.raises(ParameterError):
        RobotParams(payload=-1.0)
    with pytest.raises(ParameterError):
        RobotParams().perturbed(mass_scale=-1.0)


def test_plant_and_nominal_are_the_same_type():
    nominal = RobotParams()
    plant = nominal.perturbed(mass_scale=1.1, payload=0.05)
    assert type(plant) is type(nominal)
    assert plant.m_e == pytest.approx(1.1 * nominal.m_e + 0.05)
    assert plant.l1 == nominal.l1
    with pytest.raises(dataclasses.FrozenInstanceError):
        plant.l1 = 1.0  # type: ignore[misc]
