"""The registered variants: both env checkers, PPO trains on each, ``max_episode_steps`` is
the environment's own episode length, and the final info keeps the criteria under TimeLimit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import schonflies_env
from schonflies_env import VARIANTS
from schonflies_env.task.trajectory import TrajectoryConfig

SHORT = TrajectoryConfig(motion_time=0.2, dwell_start=0.05, dwell_end=0.05)  # 1,500 periods
IDS = sorted(VARIANTS)
END = ("ITAE", "ITASE", "IASE", "lost")


def test_variants_are_registered_with_a_time_limit():
    assert "SchonfliesFTC-v0" in IDS and len(IDS) == 9
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == VARIANTS[env_id]["max_episode_steps"]
        env = gym.make(env_id)
        assert env.spec is not None and env.spec.max_episode_steps == spec.max_episode_steps
        assert isinstance(env, gym.wrappers.TimeLimit)
        # TimeLimit and the environment's own truncation coincide
        assert env.unwrapped.core.reference_steps == spec.max_episode_steps
    assert gym.spec("SchonfliesFTC-v0").kwargs == {}  # the paper task, unchanged


@pytest.mark.parametrize("env_id", IDS)
def test_every_id_passes_both_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(env_id, trajectory=SHORT).unwrapped
    gym_check(env)
    sb3_check(env, warn=True)
    vec = gym.make_vec(env_id, num_envs=2, trajectory=SHORT)
    assert vec.unwrapped.core.max_episode_steps == VARIANTS[env_id]["max_episode_steps"]
    vec.close()


@pytest.mark.parametrize("env_id", IDS)
def test_ppo_trains_on_every_id(env_id):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gym.make(env_id, trajectory=SHORT)
    model = PPO("MlpPolicy", env, n_steps=1024, batch_size=256, n_epochs=2, seed=0, device="cpu")
    model.learn(2048)
    assert model.num_timesteps == 2048
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_final_info_keeps_the_criteria_under_time_limit():
    """The env truncates itself at the reference's end on the same step as TimeLimit; a
    shorter TimeLimit (``max_episode_steps=N``) still ends on an info with the criteria."""
    env_id = "SchonfliesFTC-Residual-ANFITSM-v0"
    env = gym.make(env_id, scenario="paper_nofault")  # the full 3.5 s reference
    env.reset(seed=0)
    zero = np.zeros(4, dtype=np.float32)
    steps, trunc, term = 0, False, False
    while not (trunc or term):
        _, _, term, trunc, info = env.step(zero)
        steps += 1
    assert not term and steps == VARIANTS[env_id]["max_episode_steps"] == 1750
    assert env.unwrapped.core.truncated[0]  # the env's own truncation, same step
    assert all(k in info for k in END) and info["ITAE"] > 0 and info["lost"] is False
    short = gym.make(env_id, scenario="paper_nofault", max_episode_steps=30)
    short.reset(seed=0)
    for k in range(30):
        _, _, term, trunc, info = short.step(zero)
        assert trunc == (k == 29) and not term
    assert all(k in info for k in END) and info["ITAE"] > 0


def test_vector_env_honours_max_episode_steps():
    vec = gym.make_vec("SchonfliesFTC-Residual-CTC-v0", num_envs=2, max_episode_steps=5,
                       trajectory=SHORT)
    vec.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, info = vec.step(np.zeros((2, 4), dtype=np.float32))
    assert trunc.all() and not term.any()
    fin = info["final_info"]
    assert all(fin["_" + k].all() for k in END) and (fin["ITAE"] > 0).all()
    assert schonflies_env.VARIANTS  # imported for the registration
