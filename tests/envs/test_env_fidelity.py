"""fidelity= through the environments: the registered ids, the kwarg on gym.make and the
vector env, a scenario's own drive, a family's drawn one, and the reset info that names it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from support import TINY

import schonflies_env  # noqa: F401
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.fidelity import level
from schonflies_env.sim.scenario import Scenario


def _run(env, steps: int = 200) -> np.ndarray:
    obs, _ = env.reset(seed=0)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.full(4, 0.02, dtype=np.float32))
        out.append(obs)
    return np.array(out)


@pytest.mark.parametrize("env_id, name", [("SchonfliesFTC-Industrial-v0", "industrial"),
                                          ("SchonfliesFTC-Worn-v0", "worn")])
def test_registered_ids_run_their_level(env_id, name):
    env = gym.make(env_id, trajectory=TINY, max_episode_steps=-1)
    _, info = env.reset(seed=0)
    assert info["fidelity"] == level(name).to_dict()
    assert env.unwrapped.scenario.fidelity == level(name)
    same = gym.make("SchonfliesFTC-v0", trajectory=TINY, fidelity=name)
    np.testing.assert_array_equal(_run(env), _run(same))
    assert not np.array_equal(_run(env), _run(gym.make("SchonfliesFTC-v0", trajectory=TINY)))


def test_the_kwarg_overrides_the_scenarios_and_none_keeps_them():
    sc = Scenario(name="mine", fidelity="worn")
    own = gym.make("SchonfliesFTC-v0", scenario=sc, trajectory=TINY)
    assert own.reset(seed=0)[1]["fidelity"]["name"] == "worn"
    over = gym.make("SchonfliesFTC-v0", scenario=sc, trajectory=TINY, fidelity="ideal")
    assert over.reset(seed=0)[1]["fidelity"]["name"] == "ideal"


def test_vector_env_and_family_draws_show_in_info():
    fam = {"family": "dr", "fidelity": {"level": "industrial", "coulomb": [0.1, 0.5],
                                        "static": [0.5, 0.7]}}
    venv = gym.make_vec("SchonfliesFTC-v0", num_envs=3, scenario=fam, trajectory=TINY)
    _, info = venv.reset(seed=1)
    c = [d["coulomb"] for d in info["fidelity"]]
    assert len(set(c)) == 3 and all(0.1 <= x <= 0.5 for x in c)
    assert all(s.fidelity.coulomb == x for s, x in zip(venv.unwrapped.scenarios, c,
                                                        strict=True))
    worn = gym.make_vec("SchonfliesFTC-v0", num_envs=2, trajectory=TINY, fidelity="worn")
    assert [d["name"] for d in worn.reset(seed=0)[1]["fidelity"]] == ["worn", "worn"]


def test_bad_fidelity_fails_at_make():
    with pytest.raises(ScenarioError, match="unknown fidelity level"):
        gym.make("SchonfliesFTC-v0", fidelity="perfect")
    with pytest.raises(ScenarioError, match=r"fidelity\.torque_bandwidth must lie in"):
        gym.make_vec("SchonfliesFTC-v0", num_envs=2, fidelity={"torque_bandwidth": 0})
