"""Kinematics of the Schönflies manipulator (Section 3, Eqs. 1-7), batched and checked.

Every function takes a :class:`~schonflies_env.robot.params.RobotParams` and arrays whose last
axis is the quantity (pose 𝒳 = [x, y, z, psi], joints Θ = [theta_1..theta_4]); any
leading axes are a batch.  Several array arguments of one call broadcast over their
leading axes (a (4,) velocity with (N, 4) poses is used for every pose) or are refused
with a ``ValueError`` before any compiled kernel runs
(:func:`schonflies_env.robot.validation.batch`).  The arithmetic lives in
:mod:`schonflies_env.robot.kernels`.
"""

from __future__ import annotations

import numpy as np

from schonflies_env.robot import kernels as K
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import (
    ForwardKinematicsError,
    SingularPoseError,
    UnreachablePoseError,
)
from schonflies_env.robot.params import (
    COND_LIMIT_SINGULAR,
    FK_MAX_ITER,
    FK_TOL,
    HOME_POSE,
    RobotParams,
)


def as_batch(a: np.ndarray | list | tuple, width: int, name: str) -> tuple[np.ndarray, tuple]:
    """Validate ``a`` (shape (..., width), real, finite) and return it as (N, width) float64
    (a C-contiguous copy) and the original leading shape."""
    (arr,), lead = V.batch([(a, width, name)])
    return arr, lead


def check_params(params: object) -> None:
    """Refuse anything but a :class:`RobotParams` (a TypeError)."""
    V.instance(params, RobotParams, "params")


def raise_for_status(status: np.ndarray, X: np.ndarray, what: str) -> None:
    bad = np.flatnonzero(status)
    if bad.size == 0:
        return
    n = int(bad[0])
    code = int(status[n])
    if code == K.UNREACHABLE:
        raise UnreachablePoseError(
            f"{what}: pose {X[n]} (batch index {n}) is out of reach: no real solution of Eq. 3"
        )
    if code == K.SINGULAR:
        raise SingularPoseError(f"{what}: pose {X[n]} (batch index {n}) is singular")
    raise ForwardKinematicsError(f"{what}: failed with status {code} at batch index {n}")


def inverse_kinematics(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """Closed-form IK (Eq. 3), working branch (elbows out).

    :raises UnreachablePoseError: when any arm cannot reach its attachment point.
    """
    check_params(params)
    X, lead = as_batch(pose, 4, "pose")
    th = np.empty_like(X)
    status = np.empty(X.shape[0], dtype=np.int64)
    K.ik_batch(params.as_array(), X, th, status)
    raise_for_status(status, X, "inverse_kinematics")
    return th.reshape(*lead, 4)


def forward_kinematics(
    params: RobotParams,
    theta: np.ndarray,
    guess: np.ndarray | None = None,
    tol: float = FK_TOL,
    max_iter: int = FK_MAX_ITER,
) -> np.ndarray:
    """FK by Newton's method on the constraints of Eq. 3, warm-started at ``guess``.

    ``guess`` defaults to the home pose.  Convergence: max_i |f_i| / l3^2 <= tol.  The
    solution is on the branch nearest the guess; callers that track a motion should
    pass the previous pose.

    :raises ForwardKinematicsError: when Newton does not converge in ``max_iter``.
    :raises SingularPoseError: when the Newton matrix J_X is singular.
    """
    check_params(params)
    V.real(tol, "tol", lo=0.0, lo_open=True, error=ValueError)
    max_iter = V.integer(max_iter, "max_iter", lo=1, hi=10_000, error=ValueError)
    (th, X), lead = V.batch([(theta, 4, "theta"),
                             (HOME_POSE if guess is None else guess, 4, "guess")])
    status = np.empty(th.shape[0], dtype=np.int64)
    iters = np.empty(th.shape[0], dtype=np.int64)
    K.fk_batch(params.as_array(), th, X, tol, max_iter, status, iters)
    raise_for_status(status, th, "forward_kinematics")
    return X.reshape(*lead, 4)


def _arm_rows(params: RobotParams, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
    check_params(params)
    X, lead = as_batch(pose, 4, "pose")
    th = np.empty_like(X)
    status = np.empty(X.shape[0], dtype=np.int64)
    p = params.as_array()
    K.ik_batch(p, X, th, status)
    raise_for_status(status, X, "jacobians")
    A = np.empty((X.shape[0], 4, 4))
    b = np.empty((X.shape[0], 4))
    K.arm_terms_batch(p, X, th, A, b, status)
    raise_for_status(status, X, "jacobians")
    return A, b, lead


def jacobians(params: RobotParams, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J_X, J_theta) of Eq. 6, with the unit lower-link vectors v_i: J_X 𝒳̇ = J_theta Θ̇."""
    A, b, lead = _arm_rows(params, pose)
    jx = A / params.l3
    jt = np.zeros_like(A)
    idx = np.arange(4)
    jt[:, idx, idx] = b / params.l3
    return jx.reshape(*lead, 4, 4), jt.reshape(*lead, 4, 4)


def conditioning(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """cond_2(J_X diag(1, 1, 1, 1/l4)): the singularity measure of docs/geometry.md §Singularity.

    The scaling makes the psi column a length like the others.  inf at a singular pose.
    """
    A, _, lead = _arm_rows(params, pose)
    scaled = A / params.l3 * np.array([1.0, 1.0, 1.0, 1.0 / params.l4])
    sv = np.linalg.svd(scaled, compute_uv=False)
    with np.errstate(divide="ignore"):
        c = np.where(sv[:, -1] > 0.0, sv[:, 0] / sv[:, -1], np.inf)
    return c.reshape(lead)


def check_regular(params: RobotParams, pose: np.ndarray, what: str = "pose") -> None:
    """Raise :class:`SingularPoseError` where the conditioning exceeds COND_LIMIT_SINGULAR."""
    c = np.atleast_1d(conditioning(params, pose))
    if np.any(c > COND_LIMIT_SINGULAR):
        n = int(np.argmax(c))
        X = np.asarray(pose, float).reshape(-1, 4)
        raise SingularPoseError(
            f"{what} {X[n]} is singular: cond(J_X diag(1,1,1,1/l4)) = {c.flat[n]:.3g} "
            f"> {COND_LIMIT_SINGULAR:g}. The symmetric poses (x = y = 0, psi = 0) are "
            "parallel singularities (docs/model.md); use the tilted workspace."
        )


def jacobian(params: RobotParams, pose: np.ndarray) -> np.ndarray:
    """J = J_X^-1 J_theta (Eq. 7), so that 𝒳̇ = J Θ̇.

    :raises SingularPoseError: at (or numerically at) a parallel singularity.
    """
    check_regular(params, pose)
    A, b, lead = _arm_rows(params, pose)
    J = np.linalg.solve(A, b[:, :, None] * np.eye(4))
    return J.reshape(*lead, 4, 4)


def joint_velocity(params: RobotParams, pose: np.ndarray, pose_dot: np.ndarray) -> np.ndarray:
    """Θ̇ = J^-1 𝒳̇ = J_theta^-1 J_X 𝒳̇ (J_theta is diagonal: no inverse needed)."""
    (X, Xd), lead = V.batch([(pose, 4, "pose"), (pose_dot, 4, "pose_dot")])
    A, b, _ = _arm_rows(params, X)
    return (np.einsum("nij,nj->ni", A, Xd) / b).reshape(*lead, 4)


def task_velocity(params: RobotParams, pose: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """𝒳̇ = J Θ̇ (Eq. 7)."""
    (X, thd), lead = V.batch([(pose, 4, "pose"), (theta_dot, 4, "theta_dot")])
    J = jacobian(params, X)
    return np.einsum("nij,nj->ni", J, thd).reshape(*lead, 4)


def arm_points(params: RobotParams, pose: np.ndarray) -> dict[str, np.ndarray]:
    """Joint positions of the four arms at the pose: base hinges A_i, elbows B_i,
    platform attachments C_i (each (..., 4, 3)) and the platform centre P (..., 3).

    Geometry of docs/model.md: A_i = l1 r_i, B_i = A_i + l2 u_i(theta_i),
    C_i = P + s_i l4 x'(psi) + t_i l5 Y.  For drawing and for checks (|C_i - B_i| = l3).
    """
    check_params(params)
    X, lead = as_batch(pose, 4, "pose")
    th = inverse_kinematics(params, X).reshape(-1, 4)
    r = np.stack([K.ARM_C, K.ARM_S, np.zeros(4)], axis=-1)  # (4, 3)
    z = np.array([0.0, 0.0, 1.0])
    A = np.broadcast_to(params.l1 * r, (X.shape[0], 4, 3))
    u = np.cos(th)[..., None] * r + np.sin(th)[..., None] * z
    B = A + params.l2 * u
    xp = np.stack([np.cos(X[:, 3]), np.zeros(len(X)), -np.sin(X[:, 3])], axis=-1)  # (N, 3)
    y = np.array([0.0, 1.0, 0.0])
    P = X[:, :3]
    C = (P[:, None, :] + params.l4 * K.PLAT_S[None, :, None] * xp[:, None, :]
         + params.l5 * K.PLAT_T[None, :, None] * y)
    return {
        "A": A.reshape(*lead, 4, 3).copy(),
        "B": B.reshape(*lead, 4, 3),
        "C": C.reshape(*lead, 4, 3),
        "P": P.reshape(*lead, 3).copy(),
    }
