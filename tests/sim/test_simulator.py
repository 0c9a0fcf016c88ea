"""The plant: energy, integrator accuracy, saturation, determinism, clean failure."""

from __future__ import annotations

import numpy as np
import pytest

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kernels as K
from schonflies_env.robot.errors import SingularPoseError, UnreachablePoseError
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import Scenario, named_scenario


def test_energy_is_conserved_without_torque_and_gravity():
    """tau = 0, g = 0: the kinetic energy drifts <= 1e-9 relative over 1 s (default RK4)."""
    robot = RobotParams(g=0.0)
    sim = SimConfig()
    plant = Plant(robot, [Scenario()] * 3, sim)
    Xd0 = np.array([[0.2, -0.1, 0.15, 0.8], [-0.3, 0.2, -0.1, -1.0], [0.05, 0.3, 0.2, 2.0]])
    plant.reset(np.tile(HOME_POSE, (3, 1)), Xd0)
    E0 = dyn.kinetic_energy(robot, plant.pose, plant.pose_dot)
    zero = np.zeros((3, 4))
    for _ in range(int(round(1.0 / sim.sample_time))):
        plant.step(zero)
    assert np.all(plant.status == K.OK)
    assert not np.allclose(plant.pose, HOME_POSE)  # it did move
    E1 = dyn.kinetic_energy(robot, plant.pose, plant.pose_dot)
    assert np.max(np.abs(E1 - E0) / E0) <= 1e-9


def test_energy_balance_with_gravity_and_torque():
    """d(T + U)/dt = tau . thetadot: integrated power equals the change in energy."""
    robot = RobotParams()
    sim = SimConfig()
    plant = Plant(robot, [Scenario()], sim)
    plant.reset(HOME_POSE)
    G = dyn.gravity_vector(robot, HOME_POSE)
    E0 = float(dyn.kinetic_energy(robot, plant.pose[0], plant.pose_dot[0])
               + dyn.potential_energy(robot, plant.pose[0]))
    work = 0.0
    thd_prev = plant.true[0, 4:].copy()
    n = int(round(0.3 / sim.sample_time))
    for k in range(n):
        tau = G + 0.2 * np.sin(np.array([5.0, 7.0, 3.0, 11.0]) * k * sim.sample_time)
        plant.step(tau[None])
        thd = plant.true[0, 4:]
        work += tau @ (0.5 * (thd + thd_prev)) * sim.sample_time  # trapezoid
        thd_prev = thd.copy()
    E1 = float(dyn.kinetic_energy(robot, plant.pose[0], plant.pose_dot[0])
               + dyn.potential_energy(robot, plant.pose[0]))
    assert abs((E1 - E0) - work) <= 1e-6 * max(abs(work), 1e-3)


def test_default_step_is_converged():
    """One RK4 step per period (the default) agrees with 20 substeps to 1e-9 rad over 1 s."""
    robot = RobotParams()
    out = []
    for sub in (1, 20):
        plant = Plant(robot, [named_scenario("paper")], SimConfig(substeps=sub))
        plant.reset(HOME_POSE)
        G = dyn.gravity_vector(robot, HOME_POSE)
        for k in range(int(round(1.0 / 2e-4))):
            t = k * 2e-4
            plant.step((G + 0.3 * np.array([np.sin(8 * t), -np.cos(5 * t), np.sin(11 * t),
                                            0.5]))[None])
        assert plant.status[0] == K.OK
        out.append(plant.true[0].copy())
    assert np.max(np.abs(out[0][:4] - out[1][:4])) <= 1e-9


def test_gravity_torque_holds_the_robot():
    robot = RobotParams()
    sc = named_scenario("paper_nofault")
    plant = Plant(robot, [sc])
    plant.reset(HOME_POSE)
    G = dyn.gravity_vector(sc.plant_params(robot), HOME_POSE)
    for _ in range(2000):
        plant.step(G[None])
    assert np.max(np.abs(plant.pose[0] - HOME_POSE)) < 1e-12


def test_saturation_clips_the_command():
    robot = RobotParams()
    plant = Plant(robot, [Scenario()], SimConfig(tau_max=5.0))
    plant.reset(HOME_POSE)
    plant.step(np.array([[100.0, -100.0, 3.0, -4.0]]))
    assert np.array_equal(plant.torque[0, :4], [5.0, -5.0, 3.0, -4.0])
    assert np.array_equal(plant.torque[0, 4:], plant.torque[0, :4])  # healthy


@pytest.mark.slow
def test_batch_equals_single_bit_for_bit():
    robot = RobotParams()
    scs = [named_scenario("paper"), Scenario(noise_theta=1e-5, noise_theta_dot=1e-3, seed=3),
           Scenario(faults=(Fault(1, "bias", onset=0.01, magnitude=2.0),), payload=0.1)]
    batch = Plant(robot, scs)
    batch.reset(HOME_POSE)
    singles = [Plant(robot, [s]) for s in scs]
    for s in singles:
        s.reset(HOME_POSE)
    G = dyn.gravity_vector(robot, HOME_POSE)
    rng = np.random.default_rng(0)
    for _ in range(300):
        tau = G + rng.normal(size=(3, 4))
        mb = batch.step(tau).copy()
        for i, s in enumerate(singles):
            assert np.array_equal(s.step(tau[i:i + 1])[0], mb[i])
    for par in (True,):
        pb = Plant(robot, scs, parallel=par)
        pb.reset(HOME_POSE)
        rng = np.random.default_rng(0)
        for _ in range(300):
            pb.step(G + rng.normal(size=(3, 4)))
        assert np.array_equal(pb.state, batch.state)


def test_same_seed_same_trajectory():
    robot = RobotParams()
    sc = Scenario(faults=(Fault(2, "intermittent", onset=0.01, magnitude=1.0, period=0.02),),
                  noise_theta=2e-5, noise_theta_dot=1e-3, seed=11, mass_scale=1.1)

    def run(seed):
        p = Plant(robot, [sc], seeds=[seed])
        p.reset(HOME_POSE)
        G = dyn.gravity_vector(robot, HOME_POSE)
        return np.array([p.step(G[None])[0].copy() for _ in range(500)])

    a, b, c = run(5), run(5), run(6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("bad", [np.full((1, 4), np.nan), np.full((1, 4), np.inf),
                                 np.zeros((1, 3)), np.zeros(4), np.zeros((2, 4))])
def test_bad_torque_is_rejected_and_changes_nothing(bad):
    plant = Plant(RobotParams(), [Scenario()])
    plant.reset(HOME_POSE)
    plant.step(np.zeros((1, 4)))
    before = (plant.state.copy(), plant.true.copy(), plant.step_count.copy(), plant.meas.copy())
    with pytest.raises(ValueError):
        plant.step(bad)
    after = (plant.state, plant.true, plant.step_count, plant.meas)
    for x, y in zip(before, after, strict=True):
        assert np.array_equal(x, y)


def test_bad_initial_pose_is_rejected_and_changes_nothing():
    plant = Plant(RobotParams(), [Scenario()])
    plant.reset(HOME_POSE)
    state = plant.state.copy()
    with pytest.raises(UnreachablePoseError):
        plant.reset([0.0, 0.0, 1.5, 0.9])
    with pytest.raises(SingularPoseError):
        plant.reset([0.0, 0.0, 0.75, 0.0])
    assert np.array_equal(plant.state, state)


def test_falling_out_of_reach_is_reported_not_nan():
    """Without torque the robot falls until an arm cannot close: status, state kept."""
    plant = Plant(RobotParams(), [Scenario()])
    plant.reset(HOME_POSE)
    for _ in range(20000):
        plant.step(np.zeros((1, 4)))
        if plant.status[0] != K.OK:
            break
    assert plant.status[0] == K.UNREACHABLE
    assert np.all(np.isfinite(plant.state))


def test_a_failing_robot_does_not_touch_its_neighbours():
    """Robots share compiled blocks (schonflies_env.robot.kernels.BLOCK columns): one that falls
    out of reach must leave every other robot exactly as it would be alone, including the
    robot in the same column of the next block."""
    robot = RobotParams()
    n = K.BLOCK + 3
    plant = Plant(robot, [Scenario()] * n, parallel=False)
    plant.reset(HOME_POSE)
    G = dyn.gravity_vector(robot, HOME_POSE)
    tau = np.tile(G, (n, 1))
    tau[0] = 0.0  # robot 0 falls until an arm cannot close
    alone = Plant(robot, [Scenario()])
    alone.reset(HOME_POSE)
    failed = False
    for _ in range(6000):
        plant.step(tau)
        alone.step(tau[K.BLOCK:K.BLOCK + 1])
        failed |= plant.status[0] == K.UNREACHABLE
    assert failed
    assert np.all(plant.status[1:] == K.OK)
    assert np.array_equal(plant.state[K.BLOCK], alone.state[0])
    assert np.array_equal(plant.state[1], plant.state[K.BLOCK])


def test_a_noise_free_episode_after_a_noisy_one_measures_the_truth():
    """A robot whose scenario changes from noisy to noise-free measures exactly its true
    state at the next reset and step: no noise sample of the old stream is left over (the
    plant once kept the last sample and added it to the next noise-free reset)."""
    noisy = Scenario(name="noisy", noise_theta=1e-3, noise_theta_dot=1e-2, seed=3)
    plant = Plant(RobotParams(), [noisy, named_scenario("nominal")])
    plant.reset(HOME_POSE)
    plant.step(np.tile(dyn.gravity_vector(RobotParams(), HOME_POSE), (2, 1)))
    assert not np.array_equal(plant.meas[0], plant.true[0])
    plant.set_scenario(0, named_scenario("nominal"))
    meas = plant.reset(HOME_POSE)
    assert np.array_equal(meas[0], plant.true[0]) and np.array_equal(meas[0], meas[1])
    plant.step(np.tile(dyn.gravity_vector(RobotParams(), HOME_POSE), (2, 1)))
    assert np.array_equal(plant.meas, plant.true)
