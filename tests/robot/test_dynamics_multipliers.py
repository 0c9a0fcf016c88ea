"""An independent derivation: the paper's constrained subsystems with Lagrange multipliers.

Eqs. 11 and 14 model the arms and the platform separately, tied by the constraints f of
Eq. 3 through multipliers λ:

    I_a Θ̈ + G_a = τ + (∂f/∂Θ)^T λ,      M_e 𝒳̈ + G_p = F_ext + (∂f/∂𝒳)^T λ,
    (∂f/∂Θ) Θ̈ + (∂f/∂𝒳) 𝒳̈ = -q̇^T ∇²f q̇.

Here f is written out again from the geometry (not from the kernels), its Jacobians and
its second directional derivative are taken by finite differences, and the 12x12 saddle
system is solved with numpy.  The plant eliminates the multipliers analytically and
integrates in task space; both must give the same accelerations.
"""

from __future__ import annotations

import numpy as np

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.params import RobotParams

ALPHA = np.deg2rad([0.0, 90.0, 180.0, 270.0])
S_SIDE = np.array([1.0, -1.0, -1.0, 1.0])
T_SHIFT = np.array([0.0, 1.0, 0.0, -1.0])


def constraints(p: RobotParams, q: np.ndarray) -> np.ndarray:
    """f_i(Θ, 𝒳) = |C_i - B_i|^2 - l3^2 (Eq. 3), q = [Θ, 𝒳]."""
    th, X = q[:4], q[4:]
    r = np.stack([np.cos(ALPHA), np.sin(ALPHA), np.zeros(4)], axis=1)
    z = np.array([0.0, 0.0, 1.0])
    B = p.l1 * r + p.l2 * (np.cos(th)[:, None] * r + np.sin(th)[:, None] * z)
    xp = np.array([np.cos(X[3]), 0.0, -np.sin(X[3])])
    C = X[:3] + p.l4 * S_SIDE[:, None] * xp + p.l5 * T_SHIFT[:, None] * np.array([0, 1.0, 0])
    return np.sum((C - B) ** 2, axis=1) - p.l3**2


def saddle_accelerations(p, th, thd, X, Xd, tau, wrench):
    q = np.r_[th, X]
    qd = np.r_[thd, Xd]
    h = 1e-6
    Phi = np.empty((4, 8))
    for k in range(8):
        d = np.zeros(8)
        d[k] = h
        Phi[:, k] = (constraints(p, q + d) - constraints(p, q - d)) / (2 * h)
    hh = 1e-4
    gamma = (constraints(p, q + hh * qd) - 2 * constraints(p, q)
             + constraints(p, q - hh * qd)) / hh**2
    Ga = -0.5 * (p.m_u + p.m_l) * p.g * p.l2 * np.cos(th)  # Eq. 13
    Gp = np.array([0.0, 0.0, -p.m_e * p.g, 0.0])  # Eq. 15
    Mq = np.diag(np.r_[np.full(4, p.i_a), p.m_e, p.m_e, p.m_e, p.i_eyy])  # Eqs. 10, 12
    K = np.zeros((12, 12))
    K[:8, :8] = Mq
    K[:8, 8:] = -Phi.T
    K[8:, :8] = Phi
    rhs = np.r_[tau - Ga, wrench - Gp, -gamma]
    sol = np.linalg.solve(K, rhs)
    return sol[:4], sol[4:8]


def test_multiplier_form_agrees_with_the_plant(robot, poses):
    rng = np.random.default_rng(12)
    worst = 0.0
    for X in poses[::25]:
        Xd = rng.normal(size=4) * np.array([0.3, 0.3, 0.3, 1.0])
        tau = rng.normal(size=4) * 2.0
        W = rng.normal(size=4)
        th = kin.inverse_kinematics(robot, X)
        thd = kin.joint_velocity(robot, X, Xd)
        thdd_ref, Xdd_ref = saddle_accelerations(robot, th, thd, X, Xd, tau, W)
        Xdd, thdd = dyn.forward_dynamics(robot, X, Xd, tau, W)
        scale = max(np.abs(thdd_ref).max(), 1.0)
        worst = max(worst, np.abs(thdd - thdd_ref).max() / scale,
                    np.abs(Xdd - Xdd_ref).max() / max(np.abs(Xdd_ref).max(), 1.0))
    assert worst <= 1e-6


def test_multiplier_form_rejects_the_printed_gravity(robot):
    """Eq. 16's printed G disagrees with Eqs. 11-15, from which it is supposed to follow."""
    X = np.array([0.05, 0.02, 0.74, 0.85])
    th = kin.inverse_kinematics(robot, X)
    zero = np.zeros(4)
    thdd_ref, _ = saddle_accelerations(robot, th, zero, X, zero, zero, zero)
    M = dyn.mass_matrix(robot, X)
    thdd_printed = np.linalg.solve(M, -dyn.gravity_vector_as_printed(robot, X))
    thdd_fixed = np.linalg.solve(M, -dyn.gravity_vector(robot, X))
    assert np.allclose(thdd_fixed, thdd_ref, rtol=1e-6, atol=1e-6)
    assert np.abs(thdd_printed - thdd_ref).max() > 1.0
