"""The plant's and the environments' input gaps found by randomised testing:
each refused with an error that names the field and its bound, or accepted as Gymnasium
accepts it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from support import TINY

import schonflies_env  # noqa: F401
from schonflies_env.robot.errors import ParameterError, ScenarioError
from schonflies_env.robot.params import HOME_POSE, RobotParams
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task.episode import EpisodeBatch


@pytest.mark.parametrize("tau, match", [
    ("x", r"torque must be numbers, got a string"),
    ([["a", "b", "c", "d"]], r"torque must be real numbers, got string values"),
    ([[1.0, np.nan, 0.0, 0.0]], r"torque must be finite"),
    ([[True, 0.0, 0.0, 0.0]], r"torque must be real numbers, got a bool"),
])
def test_plant_step_refuses_what_is_not_a_torque(tau, match):
    plant = Plant(RobotParams(), [Scenario()])
    plant.reset(HOME_POSE)
    before = plant.state.copy()
    with pytest.raises(ValueError, match=match):
        plant.step(tau)
    assert np.array_equal(plant.state, before)


@pytest.mark.parametrize("seeds, match", [
    ([1], r"seeds must be a list of 2 seeds \(one per scenario\)"),
    ([-3, 0], r"seeds\[0\] must lie in \[0, 9223372036854775807\], got -3"),
    ([0, 1.5], r"seeds\[1\] must be an integer"),
    ("ab", r"seeds must be a list of 2 seeds"),
])
def test_plant_seeds_are_checked(seeds, match):
    with pytest.raises(ValueError, match=match):
        Plant(RobotParams(), [Scenario(), Scenario()], seeds=seeds)


def test_mass_scale_has_a_lower_plausibility_bound():
    with pytest.raises(ScenarioError, match=r"mass_scale must lie in \[0\.1, 10\]"):
        Scenario(mass_scale=1e-300)
    with pytest.raises(ParameterError, match=r"mass_scale must lie in \[0\.1, 10\]"):
        RobotParams().perturbed(mass_scale=0.05)
    assert Scenario(mass_scale=0.1).mass_scale == 0.1


@pytest.mark.parametrize("kw, match", [
    ({"reward_scale": 1e300}, r"reward_scale must lie in \(0, 1e\+09\]"),
    ({"reward_scale": 1e308}, r"reward_scale must lie in \(0, 1e\+09\]"),
    ({"effort_weight": 1e300}, r"effort_weight must lie in \[0, 1e\+06\]"),
])
def test_reward_scales_are_bounded(kw, match):
    with pytest.raises(ValueError, match=match):
        gym.make("SchonfliesFTC-v0", trajectory=TINY, **kw)
    with pytest.raises(ValueError, match=match):
        EpisodeBatch([Scenario()], trajectory=TINY, **kw)


def test_the_largest_scales_give_a_finite_reward_and_terminate():
    env = gym.make("SchonfliesFTC-v0", trajectory=TINY, reward_scale=1e9, effort_weight=1e6)
    env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        _, r, term, trunc, _ = env.step(np.ones(4, dtype=np.float32))  # full torque: lost
        assert np.isfinite(r)
        total += r
        done = term or trunc
    assert term and np.isfinite(total)


def test_reset_accepts_any_non_negative_seed_as_gymnasium_does():
    env = gym.make("SchonfliesFTC-Random-v0", trajectory=TINY)
    a, ia = env.reset(seed=2**64 + 7)
    b, ib = env.reset(seed=2**64 + 7)
    assert np.array_equal(a, b) and ia == ib
    with pytest.raises(ValueError, match=r"seed must lie in \[0, inf\], got -1"):
        env.reset(seed=-1)
    venv = gym.make_vec("SchonfliesFTC-v0", num_envs=2, trajectory=TINY)
    venv.reset(seed=2**70)


def test_a_list_of_scenarios_for_the_single_env_is_a_scenario_error():
    with pytest.raises(ScenarioError, match="one spec, not a list"):
        gym.make("SchonfliesFTC-v0", scenario=["paper"])
