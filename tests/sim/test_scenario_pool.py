"""ScenarioPool (a fixed list of scenarios drawn at every reset) and BaseAlone (the zero
residual as a policy) on the residual environment."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from support import SHORT

import schonflies_env  # noqa: F401
from schonflies_env.envs.residual import BaseAlone
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.families import ScenarioPool
from schonflies_env.sim.scenario import named_scenario, random_scenario


def test_pool_draws_only_its_scenarios_unrenamed() -> None:
    scs = tuple(random_scenario(np.random.default_rng(s), name=f"p{s}") for s in range(3))
    env = gym.make("SchonfliesFTC-v0", scenario=ScenarioPool(scs), trajectory=SHORT)
    names = set()
    for seed in range(12):
        _, info = env.reset(seed=seed)
        names.add(info["scenario"])
        assert env.unwrapped.scenario in scs
    assert names <= {"p0", "p1", "p2"} and len(names) > 1


def test_pool_refuses_bad_content() -> None:
    with pytest.raises(ScenarioError):
        ScenarioPool(())
    with pytest.raises(ScenarioError):
        ScenarioPool(("paper",))  # type: ignore[arg-type]


def test_base_alone_is_the_base() -> None:
    """evaluate_policy-style loop: BaseAlone on the residual env equals a zero action."""
    kw = dict(base="ctc", scenario=named_scenario("paper"), trajectory=SHORT)
    a, b = gym.make("SchonfliesFTC-v0", **kw), gym.make("SchonfliesFTC-v0", **kw)
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    pol = BaseAlone()
    act, state = pol.predict(oa)
    assert act.shape == (4,) and state is None
    assert pol.predict(np.zeros((3, 29)))[0].shape == (3, 4)
    for _ in range(50):
        oa, ra, *_ = a.step(pol.predict(oa)[0])
        ob, rb, *_ = b.step(np.zeros(4))
        assert np.array_equal(oa, ob) and ra == rb
