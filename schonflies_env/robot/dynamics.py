"""Lagrangian dynamics of the manipulator (Section 4, Eqs. 8-16), batched and checked.

    tau = M(Θ) Θ̈ + C(Θ, Θ̇) Θ̇ + G(Θ) + F,            (Eq. 16)
    M = I_a + J^T M_e J,  C Θ̇ = J^T M_e J̇ Θ̇,  G = +(G_a + J^T G_p),  F = -J^T F_ext.

The paper prints G = -(G_a + J^T G_p); that sign is wrong (G must be dU/dΘ, see
docs/model.md and tests/robot/test_dynamics.py).  Functions take the pose 𝒳 (the plant's
state is in task space) or, through :func:`joint_space_model`, measured joints Θ with a
warm start for forward kinematics (what a controller has).  Array arguments broadcast
over their leading (batch) axes or are refused with a ``ValueError`` before any compiled
kernel runs (:func:`schonflies_env.robot.validation.batch`).
"""

from __future__ import annotations

import numpy as np

from schonflies_env.robot import kernels as K
from schonflies_env.robot import validation as V
from schonflies_env.robot.kinematics import (
    check_params,
    check_regular,
    inverse_kinematics,
    joint_velocity,
    raise_for_status,
)
from schonflies_env.robot.params import N_PARAMS, RobotParams


def joint_model_rows(p: np.ndarray, th: np.ndarray, thd: np.ndarray, X: np.ndarray,
                     solve_fk: bool) -> dict[str, np.ndarray]:
    """The compiled joint-space model on (n, 4) C-contiguous float64 rows, unchecked.

    ``X`` is the FK warm start (``solve_fk``) or the pose, and is updated in place; rows
    that fail keep a nonzero ``status`` (no exception).  The one call into the kernel for
    the checked API below and :class:`controllers.base.NominalModel` (the compiled control
    laws call :func:`~schonflies_env.robot.kernels.joint_model` directly).
    """
    n = th.shape[0]
    out = {
        "M": np.empty((n, 4, 4)),
        "coriolis": np.empty((n, 4)),
        "gravity": np.empty((n, 4)),
        "J": np.empty((n, 4, 4)),
        "jdot_thetadot": np.empty((n, 4)),
        "pose": X,
        "status": np.empty(n, dtype=np.int64),
    }
    K.joint_model_batch(
        p, th, thd, X, out["M"], out["coriolis"], out["gravity"], out["J"],
        out["jdot_thetadot"], out["status"], solve_fk,
    )
    return out


def _joint_model(
    params: RobotParams | np.ndarray,
    theta: np.ndarray,
    theta_dot: np.ndarray,
    pose: np.ndarray,
    solve_fk: bool = False,
    raise_errors: bool = True,
) -> dict[str, np.ndarray]:
    (th, thd, X), lead = V.batch([(theta, 4, "theta"), (theta_dot, 4, "theta_dot"),
                                  (pose, 4, "guess" if solve_fk else "pose")])
    if isinstance(params, np.ndarray):
        p = V.real_array(params, "params")
        if p.shape != (N_PARAMS,):
            raise ValueError(f"params must be a flat parameter array, got {p.shape}")
    else:
        check_params(params)
        p = params.as_array()
    out = joint_model_rows(p, th, thd, X, solve_fk)
    if raise_errors:
        raise_for_status(out["status"], X, "joint_space_model")
    for k, v in out.items():
        out[k] = v.reshape(lead + v.shape[1:])
    return out


def joint_space_model(
    params: RobotParams,
    theta: np.ndarray,
    theta_dot: np.ndarray,
    guess: np.ndarray,
) -> dict[str, np.ndarray]:
    """M, C Θ̇, G, J, J̇ Θ̇ and the pose at measured joints, with FK warm-started at ``guess``.

    This is the nominal model a controller evaluates (CTC, SMC, the FDI residual of
    Eq. 42).  Returns a dict with keys ``M``, ``coriolis`` (= C Θ̇), ``gravity``, ``J``,
    ``jdot_thetadot``, ``pose``, ``status``.
    """
    return _joint_model(params, theta, theta_dot, guess, solve_fk=True)


def jdot_thetadot(params: RobotParams, pose: np.ndarray, pose_dot: np.ndarray) -> np.ndarray:
    """J̇ Θ̇, the velocity-product part of 𝒳̈ = J Θ̈ + J̇ Θ̇, from the second derivative of Eq. 3."""
    (X, Xd), lead = V.batch([(pose, 4, "pose"), (pose_dot, 4, "pose_dot")])
    check_regular(params, X)
    th = inverse_kinematics(params, X)
    thd = joint_velocity(params, X, Xd)
    out = np.empty((X.shape[0], 4))
    status = np.empty(X.shape[0], dtype=np.int64)
    K.jdot_thetadot_batch(params.as_array(), np.ascontiguousarray(X), np.ascontiguousarray(th),
                          np.ascontiguousarray(thd), out, status)
    raise_for_status(status, X, "jdot_thetadot")
    return out.reshape(*lead, 4)


def _at_pose(params: RobotParams, pose: np.ndarray, pose_dot: np.ndarray | None = None,
             *extra: tuple[object, int, str]):
    """The joint model at the poses (and rates), with ``extra`` arrays broadcast along:
    returns (model, leading shape, extra arrays as (N, width))."""
    items = [(pose, 4, "pose"), (np.zeros(4) if pose_dot is None else pose_dot, 4, "pose_dot")]
    (X, Xd, *rest), lead = V.batch(items + list(extra))
    check_regular(params, X)
    th = inverse_kinematics(params, X)
    thd = joint_velocity(params, X, Xd)
    return _joint_model(params, th, thd, X), lead, rest


def mass_matrix(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """M = I_a + J^T M_e J (Eq. 16) at the pose 𝒳."""
    out, lead, _ = _at_pose(params, pose)
    return out["M"].reshape(*lead, 4, 4)


def coriolis_vector(params: RobotParams, pose: np.ndarray, pose_dot: np.ndarray) -> np.ndarray:
    """C Θ̇ = J^T M_e J̇ Θ̇ (Eq. 16)."""
    out, lead, _ = _at_pose(params, pose, pose_dot)
    return out["coriolis"].reshape(*lead, 4)


def gravity_vector(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """G = +(G_a + J^T G_p) = dU/dΘ (Eq. 16 with its sign fixed)."""
    out, lead, _ = _at_pose(params, pose)
    return out["gravity"].reshape(*lead, 4)


def gravity_vector_as_printed(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """The paper's printed G = -(G_a + J^T G_p) (Eq. 16), kept only to show that it is wrong."""
    return -gravity_vector(params, pose)


def external_torque(params: RobotParams, pose: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """F = -J^T F_ext (Eq. 16); F_ext = [F_x, F_y, F_z, M_y] on the platform, base frame."""
    out, lead, (W,) = _at_pose(params, pose, None, (wrench, 4, "wrench"))
    return -np.einsum("nji,nj->ni", out["J"].reshape(-1, 4, 4), W).reshape(*lead, 4)


def inverse_dynamics(
    params: RobotParams,
    pose: np.ndarray,
    pose_dot: np.ndarray,
    theta_ddot: np.ndarray,
    wrench: np.ndarray | None = None,
) -> np.ndarray:
    """tau = M Θ̈ + C Θ̇ + G + F (Eq. 16), evaluated in joint space."""
    extra = [(theta_ddot, 4, "theta_ddot")]
    if wrench is not None:
        extra.append((wrench, 4, "wrench"))
    out, lead, rest = _at_pose(params, pose, pose_dot, *extra)
    thdd = rest[0]
    M = out["M"].reshape(-1, 4, 4)
    tau = np.einsum("nij,nj->ni", M, thdd) + out["coriolis"].reshape(-1, 4)
    tau += out["gravity"].reshape(-1, 4)
    if wrench is not None:
        W = rest[1]
        tau -= np.einsum("nji,nj->ni", out["J"].reshape(-1, 4, 4), W)
    return tau.reshape(*lead, 4)


def forward_dynamics(
    params: RobotParams,
    pose: np.ndarray,
    pose_dot: np.ndarray,
    tau: np.ndarray,
    wrench: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(𝒳̈, Θ̈) for the torque tau, solved in task space (the plant's own code path).

    Uses Lambda 𝒳̈ = ... with one Cholesky (see :mod:`schonflies_env.robot.kernels`), then
    Θ̈ = J_theta^-1 (J_X 𝒳̈ - q).  Independent of :func:`inverse_dynamics`, which goes
    through J and M in joint space: the tests check one against the other.
    """
    check_params(params)
    (X, Xd, T, W), lead = V.batch([(pose, 4, "pose"), (pose_dot, 4, "pose_dot"),
                                   (tau, 4, "tau"),
                                   (np.zeros(4) if wrench is None else wrench, 4, "wrench")])
    n = X.shape[0]
    Xdd = np.empty((n, 4))
    th = np.empty((n, 4))
    thd = np.empty((n, 4))
    status = np.empty(n, dtype=np.int64)
    K.task_accel_batch(params.as_array(), X, Xd, T, W, Xdd, th, thd, status)
    raise_for_status(status, X, "forward_dynamics")
    out = _joint_model(params, th, thd, X)
    thdd = np.linalg.solve(out["J"], (Xdd - out["jdot_thetadot"])[:, :, None])[:, :, 0]
    return Xdd.reshape(*lead, 4), thdd.reshape(*lead, 4)


def kinetic_energy(params: RobotParams, pose: np.ndarray, pose_dot: np.ndarray) -> np.ndarray:
    """T = 1/2 I_a |Θ̇|^2 + 1/2 𝒳̇^T M_e 𝒳̇ (Eq. 10)."""
    (X, Xd), lead = V.batch([(pose, 4, "pose"), (pose_dot, 4, "pose_dot")])
    thd = joint_velocity(params, X, Xd).reshape(-1, 4)
    me = np.array([params.m_e, params.m_e, params.m_e, params.i_eyy])
    t = 0.5 * params.i_a * np.sum(thd**2, axis=-1) + 0.5 * np.sum(me * Xd**2, axis=-1)
    return t.reshape(lead)


def potential_energy(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """U = -1/2 (m_U + m_L) g l2 sum sin theta_i - m_e g z (Eq. 9; Z points down)."""
    check_params(params)
    X, lead = V.batch([(pose, 4, "pose")])
    X = X[0]
    th = inverse_kinematics(params, X)
    u = -params.g_a * np.sum(np.sin(th), axis=-1) - params.m_e * params.g * X[:, 2]
    return u.reshape(lead)
