"""The plant against an independent MuJoCo model of the same mechanism.

schonflies_env/robot/mujoco_model.py builds the MJCF from RobotParams (same point-mass lumping,
loops closed by connect equalities).  Two MuJoCo paths are compared with the project:

* the rigid constraint solve from MuJoCo's own M, bias forces, constraint Jacobian and
  Jdot qvel ("kkt"): must agree with ``forward_dynamics`` to rounding (asserted <= 1e-6
  relative as required; measured ~8e-13, proportional to the 1e-12 kg m^2 axial
  inertia MuJoCo needs on the point-mass links);
* MuJoCo's own soft-constraint solver and ``mj_step`` with its RK4 ("mujoco").

Measured (2 cores, mujoco 4.0.1): acceleration max relative error 2.5e-13 on these 12
cases, 8e-13 on 20 others (kkt); 0.8e-3-1e-3 for MuJoCo's own qacc (the regulariser at
solimp 0.9999).  1 s open loop
from HOME_POSE under G + a small constant torque, MuJoCo RK4 at dt = 1e-4 vs the Plant:
2.1e-9 (m, rad) and 1.0e-8 (m/s, rad/s); 3.3e-8 / 8.2e-9 / 2.1e-9 / 5.2e-10 at
dt = 4, 2, 1, 0.5e-4, i.e. O(dt^2): it is MuJoCo's constraint compliance (the reference
time constant is tied to 2 dt), not integration error (RK4 is O(dt^4) and the Plant's own
step error is ~3e-14 rad, tests/sim/test_simulator.py).  The rigid kkt path integrated with
RK4 at the same dt closes that gap to 7e-15 (m, rad) and 4e-14 (m/s, rad/s) over 1 s.
"""

from __future__ import annotations

import numpy as np
import pytest
from support import workspace_samples

from schonflies_env.robot.dynamics import forward_dynamics, gravity_vector
from schonflies_env.robot.kinematics import conditioning
from schonflies_env.robot.params import HOME_POSE, RobotParams
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import named_scenario

mujoco = pytest.importorskip("mujoco")
mm = pytest.importorskip("schonflies_env.robot.mujoco_model")

DTAU = np.array([0.05, -0.03, 0.04, -0.02])  # N m on top of gravity compensation


def _cases(n: int = 12, seed: int = 3):
    rng = np.random.default_rng(seed)
    poses = workspace_samples(n, seed=seed)
    vels = rng.uniform(-1.0, 1.0, (n, 4)) * [0.5, 0.5, 0.5, 2.0]
    return poses, vels, rng


@pytest.fixture(scope="module")
def model_data(robot):
    m = mm.build_model(robot)
    return m, mujoco.MjData(m)


def test_model_structure(model_data, robot):
    m, _ = model_data
    assert (m.nv, m.nu, m.neq) == (16, 4, 4)  # 4 platform + 4 shoulders + 4 x 2 elbows
    total = robot.m_p + robot.payload + 4 * (robot.m_u + robot.m_l)
    assert np.isclose(m.body_mass.sum(), total, rtol=1e-14)
    assert np.allclose(m.opt.gravity, [0.0, 0.0, robot.g])  # Z down: gravity along +Z


def test_state_closes_the_loops(model_data, robot):
    m, d = model_data
    poses, vels, _ = _cases()
    for X, Xd in zip(poses, vels, strict=True):
        mm.set_state(m, d, X, Xd, robot)
        assert mm.loop_residual(m, d) < 1e-12
        J = mm._loop_jacobians(m, d)
        assert np.abs(J @ d.qvel).max() < 1e-12
        assert np.allclose(mm.task_state(m, d), np.r_[X, Xd], rtol=0, atol=1e-15)


def test_accelerations_agree(model_data, robot):
    """(a) forward_dynamics vs MuJoCo's rigid-constraint acceleration, tilted workspace."""
    m, d = model_data
    poses, vels, rng = _cases()
    assert conditioning(robot, poses).max() < 20.0  # regular poses only
    worst = worst_joint = 0.0
    for X, Xd in zip(poses, vels, strict=True):
        tau = gravity_vector(robot, X) + rng.uniform(-2.0, 2.0, 4)
        ref, ref_joint = forward_dynamics(robot, X, Xd, tau)
        got = mm.task_acceleration(robot, X, Xd, tau, model=m, data=d)
        worst = max(worst, np.abs(got - ref).max() / np.abs(ref).max())
        got_joint = mm.kkt_qacc(m, d)[mm.shoulder_dofs(m)]  # same state, still set
        worst_joint = max(worst_joint,
                          np.abs(got_joint - ref_joint).max() / np.abs(ref_joint).max())
    assert worst <= 1e-6, worst  # measured 2.5e-13
    assert worst_joint <= 1e-6, worst_joint  # measured 2.9e-13


def test_perturbed_robot_agrees(robot):
    """Mass mismatch and a payload change the masses the same way in both models."""
    p = robot.perturbed(mass_scale=1.05, payload=0.1)
    X, Xd = HOME_POSE + [0.05, -0.02, 0.01, 0.1], np.array([0.2, -0.1, 0.1, 0.5])
    tau = gravity_vector(p, X) + DTAU
    ref = forward_dynamics(p, X, Xd, tau)[0]
    got = mm.task_acceleration(p, X, Xd, tau)
    assert np.abs(got - ref).max() / np.abs(ref).max() <= 1e-6


def test_native_solver_is_soft(model_data, robot):
    """MuJoCo's own qacc differs only by its constraint softness: ~1e-3 relative at the
    hardest settings (solimp 0.9999), not more."""
    m, d = model_data
    poses, vels, rng = _cases(6)
    worst = 0.0
    for X, Xd in zip(poses, vels, strict=True):
        tau = gravity_vector(robot, X) + rng.uniform(-2.0, 2.0, 4)
        ref = forward_dynamics(robot, X, Xd, tau)[0]
        got = mm.task_acceleration(robot, X, Xd, tau, method="mujoco", model=m, data=d)
        worst = max(worst, np.abs(got - ref).max() / np.abs(ref).max())
    assert 1e-6 < worst < 5e-3, worst


def _plant_run(robot, tau, seconds: float, every: int = 5000) -> np.ndarray:
    pl = Plant(robot, [named_scenario("nominal")])
    pl.reset(HOME_POSE)
    n = int(round(seconds / pl.config.sample_time))
    rows = [pl.state[0].copy()]
    for k in range(n):
        pl.step(tau[None])
        if (k + 1) % every == 0:
            rows.append(pl.state[0].copy())
    assert (pl.status == 0).all()
    return np.array(rows)


def test_open_loop_1s_mujoco_rk4(robot):
    """(b) 1 s from HOME_POSE under G + DTAU: Plant vs mj_step (RK4, dt = 1e-4).

    The gap is MuJoCo's constraint compliance, O(dt^2) (its reference time constant is
    2 dt): measured 2.1e-9 / 1.0e-8 at dt = 1e-4 and 4x that at 2e-4 (checked here),
    where RK4's own error would shrink 16x.  Tolerances: 5x the measured gap."""
    tau = gravity_vector(robot, HOME_POSE) + DTAU
    plant = _plant_run(robot, tau, 1.0)[-1]
    assert np.abs(plant[:4] - HOME_POSE).max() > 0.1  # it really moves (psi by ~0.27)
    assert conditioning(robot, plant[:4]) < 20.0
    gaps = {}
    for dt in (1e-4, 2e-4):
        _, rows = mm.simulate(robot, HOME_POSE, np.zeros(4), tau, 1.0, dt)
        gaps[dt] = (np.abs(rows[-1, :4] - plant[:4]).max(),
                    np.abs(rows[-1, 4:] - plant[4:]).max())
    pos, vel = gaps[1e-4]
    assert pos <= 1e-8 and vel <= 5e-8, gaps
    assert 3.0 < gaps[2e-4][0] / pos < 5.5, gaps  # O(dt^2): compliance, not RK4


def test_open_loop_rigid_kkt_rk4(robot):
    """The same run integrated with RK4 (h = 1e-4) on MuJoCo's rigid KKT accelerations:
    only integration and rounding remain (both RK4, O(h^4); the Plant's own step error
    is ~3e-14 rad).  0.3 s to keep the test short; measured 7e-15 / 4e-14 over 1 s."""
    tau = gravity_vector(robot, HOME_POSE) + DTAU
    plant = _plant_run(robot, tau, 0.3, every=1500)[-1]
    _, rows = mm.simulate(robot, HOME_POSE, np.zeros(4), tau, 0.3, 1e-4, method="kkt")
    assert np.abs(rows[-1, :4] - plant[:4]).max() <= 1e-10
    assert np.abs(rows[-1, 4:] - plant[4:]).max() <= 1e-9


def test_realtime_factor(robot):
    rtf = mm.realtime_factor(robot, seconds=0.05)
    assert np.isfinite(rtf) and rtf > 0.0


def test_missing_mujoco_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r'pip install -e "\.\[mujoco\]"'):
        mm.build_model(RobotParams())


# The drive train (docs/fidelity.md), effect by effect: the plant's Fidelity against the
# same parameters in MuJoCo (armature, joint damping, the actuator's gain and first-order
# filter), from HOME_POSE under G + DTAU at the rigid run's tolerances (1e-8 m/rad, 5e-8 m/s,
# rad/s).  (fidelity, MuJoCo drive, seconds, plant substeps)
DRIVES = {
    "reflected inertia": ({"gear_ratio": 10.0, "motor_inertia": 0.263e-4},
                          {"armature": 100 * 0.263e-4}, 1.0, 1),
    "viscous friction": ({"viscous": 0.225}, {"damping": 0.225}, 1.0, 1),
    # 0.3 s: the uncompensated 5 % loss lets the robot sag 1.5 rad in 1 s, where MuJoCo's
    # constraint compliance alone exceeds the tolerance
    "gear efficiency": ({"gear_efficiency": 0.95}, {"gain": 0.95}, 0.3, 1),
    # The lag changes the torque within one step (0.22 ms against h = 0.2 ms): the plant's
    # RK4 resolves it to 1.1e-5 rad over 1 s at the default step, 6.9e-7 / 4.5e-8 / 4.7e-9
    # with 2 / 4 / 8 substeps (4th order; MuJoCo's own gap at dt = 1e-4 is 2e-9), so the
    # comparison runs the plant at 8 substeps and checks the order at 1 and 2.
    "torque loop": ({"torque_bandwidth": 4590.0}, {"time_constant": 1.0 / 4590.0}, 1.0, 8),
}


def _drive_run(robot, fid: dict, tau, seconds: float, substeps: int) -> np.ndarray:
    from schonflies_env.robot.params import SimConfig
    from schonflies_env.sim.scenario import Scenario
    pl = Plant(robot, [Scenario(name="nominal", fidelity=fid)], SimConfig(substeps=substeps))
    pl.reset(HOME_POSE)
    for _ in range(int(round(seconds / pl.config.sample_time))):
        pl.step(tau[None])
    assert (pl.status == 0).all()
    return pl.state[0].copy()


@pytest.mark.parametrize("effect", list(DRIVES))
def test_drive_effect_agrees_with_mujoco(robot, effect):
    fid, drive, seconds, substeps = DRIVES[effect]
    tau = gravity_vector(robot, HOME_POSE) + DTAU
    plant = _drive_run(robot, fid, tau, seconds, substeps)
    rigid = _drive_run(robot, {}, tau, seconds, 1)
    _, rows = mm.simulate(robot, HOME_POSE, np.zeros(4), tau, seconds, 1e-4, drive=drive)
    pos, vel = np.abs(rows[-1, :4] - plant[:4]).max(), np.abs(rows[-1, 4:] - plant[4:]).max()
    assert pos <= 1e-8 and vel <= 5e-8, (pos, vel)
    assert np.abs(plant[:4] - rigid[:4]).max() > 1e3 * max(pos, 1e-9)  # the effect is seen
    if substeps > 1:  # the default step's gap is the plant's RK4 error (4th order)
        g1, g2 = (np.abs(rows[-1, :4] - _drive_run(robot, fid, tau, seconds, s)[:4]).max()
                  for s in (1, 2))
        assert g1 <= 2e-5 and g1 / g2 > 10.0, (g1, g2)


def test_coulomb_friction_agrees_with_mujoco_frictionloss_while_sliding(robot):
    """MuJoCo's friction loss (a dry-friction constraint) against the plant's regularised
    Coulomb torque f_c v / sqrt(v^2 + eps^2), 50 ms from a state where every joint slides
    (|thetadot| > 0.6 rad/s throughout): the two differ by at most f_c eps^2 / (2 v_min^2),
    so the gap must fall as eps^2 and stay under the bound that torque gap gives."""
    from schonflies_env.robot.kinematics import joint_velocity
    from schonflies_env.sim.scenario import Scenario
    Xd = np.array([0.13696169, -0.23021329, -0.45902648, -1.93388946])
    assert np.abs(joint_velocity(robot, HOME_POSE, Xd)).min() > 1.3
    tau, fc, seconds = gravity_vector(robot, HOME_POSE), 0.5, 0.05

    def run(fid):
        pl = Plant(robot, [Scenario(fidelity=fid)])
        pl.reset(HOME_POSE, Xd)
        vmin = np.inf
        for _ in range(int(round(seconds / pl.config.sample_time))):
            pl.step(tau[None])
            vmin = min(vmin, np.abs(pl.true[0, 4:]).min())
        return pl.state[0].copy(), vmin

    _, rows = mm.simulate(robot, HOME_POSE, Xd, tau, seconds, 1e-4, drive={"frictionloss": fc})
    gaps = {}
    for eps in (0.01, 0.005):
        state, vmin = run({"coulomb": fc, "static": fc, "friction_width": eps})
        assert vmin > 0.6
        gaps[eps] = np.abs(rows[-1, :4] - state[:4]).max()
        dtau = fc * eps**2 / (2 * vmin**2)  # the torque gap's bound while sliding
        assert gaps[eps] <= dtau / robot.i_a * seconds**2 / 2, (eps, gaps[eps])
    assert 3.5 < gaps[0.01] / gaps[0.005] < 4.5, gaps  # the regularisation's eps^2
    rigid, _ = run({})
    assert np.abs(state[:4] - rigid[:4]).max() > 1e4 * gaps[0.005]  # friction is seen
