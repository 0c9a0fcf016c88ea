"""The numbers behind the physics tests: how far inside each tolerance the model is.

    python benchmarks/physics_report.py

The tests (tests/robot/test_kinematics.py, test_dynamics.py, test_simulator.py) assert the
bounds; this prints the measured values on the same poses (home, a 4^4 grid over the
default workspace, 200 random poses).
"""

from __future__ import annotations

import itertools

import numpy as np

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.params import HOME_POSE, WORKSPACE, RobotParams
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import Scenario


def poses() -> np.ndarray:
    axes = [np.linspace(*WORKSPACE[k], 4) for k in ("x", "y", "z", "psi")]
    lo = np.array([WORKSPACE[k][0] for k in ("x", "y", "z", "psi")])
    hi = np.array([WORKSPACE[k][1] for k in ("x", "y", "z", "psi")])
    rand = lo + (hi - lo) * np.random.default_rng(0).random((200, 4))
    return np.vstack([HOME_POSE, np.array(list(itertools.product(*axes))), rand])


def d_dtheta(f, theta: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of f(theta) in each joint, stacked on a last axis."""
    return np.stack([(f(theta + h * e) - f(theta - h * e)) / (2 * h) for e in np.eye(4)],
                    axis=-1)


def main() -> None:
    robot = RobotParams()
    X = poses()
    rows = []

    free = RobotParams(g=0.0)
    pl = Plant(free, [Scenario()] * 3)
    Xd0 = np.array([[0.2, -0.1, 0.15, 0.8], [-0.3, 0.2, -0.1, -1.0], [0.05, 0.3, 0.2, 2.0]])
    pl.reset(np.tile(HOME_POSE, (3, 1)), Xd0)
    e0 = dyn.kinetic_energy(free, pl.pose, pl.pose_dot)
    for _ in range(5000):
        pl.step(np.zeros((3, 4)))
    e1 = dyn.kinetic_energy(free, pl.pose, pl.pose_dot)
    rows.append(("kinetic energy drift, tau = 0, g = 0, 1 s (relative)",
                 np.max(np.abs(e1 - e0) / e0), 1e-9))

    s = X[::7]
    th = kin.inverse_kinematics(robot, s)
    J = kin.jacobian(robot, s)
    Jfd = d_dtheta(lambda t: kin.forward_kinematics(robot, t, guess=s), th)
    rows.append(("J vs central differences of FK (relative)",
                 (np.abs(J - Jfd).max(axis=(1, 2)) / np.abs(J).max(axis=(1, 2))).max(), 1e-6))

    s = X[::9]
    Xd = np.random.default_rng(2).normal(size=s.shape) * np.array([0.3, 0.3, 0.3, 1.0])
    h = 1e-5
    thdd = (kin.joint_velocity(robot, s + h * Xd, Xd)
            - kin.joint_velocity(robot, s - h * Xd, Xd)) / (2 * h)
    expected = -np.einsum("nij,nj->ni", kin.jacobian(robot, s), thdd)
    got = dyn.jdot_thetadot(robot, s, Xd)
    rows.append(("Jdot thetadot vs finite differences (relative)",
                 (np.abs(got - expected).max(1) / np.abs(expected).max(1)).max(), 1e-6))

    th = kin.inverse_kinematics(robot, X)
    back = kin.forward_kinematics(robot, th, guess=X + np.array([0.01, -0.01, 0.01, 0.02]))
    rows.append(("IK o FK round trip [m, rad]", np.abs(back - X).max(), 1e-10))

    M = dyn.mass_matrix(robot, X)
    rows.append(("M asymmetry [kg m^2]", np.abs(M - np.swapaxes(M, -1, -2)).max(), 1e-12))
    rows.append(("-(min eigenvalue of M - I_a) [kg m^2] (<= 0: M >= I_a > 0)",
                 -(np.linalg.eigvalsh(M).min() - robot.i_a), 0.0))

    s = X[::11]
    th = kin.inverse_kinematics(robot, s)
    G = dyn.gravity_vector(robot, s)
    Gfd = d_dtheta(lambda t: dyn.potential_energy(robot, kin.forward_kinematics(robot, t, guess=s)),
                   th)
    rows.append(("G vs gradient of U (Eq. 9) [N m]", np.abs(G - Gfd).max(), 1e-8))
    printed = dyn.gravity_vector_as_printed(robot, s)
    rows.append(("paper's printed G vs gradient of U [N m] (must FAIL)",
                 np.abs(printed - Gfd).max(), 1e-8))

    rng = np.random.default_rng(4)
    Xd = rng.normal(size=X.shape) * 0.5
    tau = rng.normal(size=X.shape) * 3.0
    W = rng.normal(size=X.shape)
    _, thdd = dyn.forward_dynamics(robot, X, Xd, tau, W)
    rows.append(("inverse(forward dynamics) - tau [N m]",
                 np.abs(dyn.inverse_dynamics(robot, X, Xd, thdd, W) - tau).max(), 1e-9))
    rows.append(("max cond(J_X diag(1,1,1,1/l4)) over the workspace",
                 kin.conditioning(robot, X).max(), 20.0))

    print("| check | measured | tolerance | |")
    print("|---|---:|---:|---|")
    for name, v, tol in rows:
        print(f"| {name} | {v:.3g} | {tol:g} | {'ok' if v <= tol else 'EXCEEDS'} |")


if __name__ == "__main__":
    main()
