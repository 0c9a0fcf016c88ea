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


DR = ("ideal", {"level": "industrial", "coulomb": [0.25, 0.6], "static": [0.6, 0.9],
                "friction_width": 0.0075,
                "command_delay": [0, 1]})


def test_pool_draws_the_plant_per_episode_from_its_mixture() -> None:
    """Domain randomisation: every reset's plant is a draw of one mixture component (its
    ranges respected), in ``info``, and the same seed gives the same plant."""
    scs = tuple(random_scenario(np.random.default_rng(s), name=f"p{s}") for s in range(3))
    env = gym.make("SchonfliesFTC-v0", scenario=ScenarioPool(scs, fidelity=DR),
                   trajectory=SHORT)
    seen = set()
    for seed in range(16):
        _, info = env.reset(seed=seed)
        fid = env.unwrapped.scenario.fidelity
        assert info["fidelity"] == fid.to_dict()
        if fid.is_ideal:
            seen.add("ideal")
            continue
        seen.add("industrial")
        assert 0.25 <= fid.coulomb <= 0.6 and 0.6 <= fid.static <= 0.9
        assert fid.command_delay in (0, 1) and fid.gear_ratio == 10.0  # the level's rest
        assert env.unwrapped.scenario.name in {"p0", "p1", "p2"}
    assert seen == {"ideal", "industrial"}
    again = gym.make("SchonfliesFTC-v0", scenario=ScenarioPool(scs, fidelity=DR),
                     trajectory=SHORT)
    for seed in (3, 11):
        env.reset(seed=seed)
        again.reset(seed=seed)
        assert env.unwrapped.scenario == again.unwrapped.scenario


def test_pool_without_fidelity_draws_as_before() -> None:
    """fidelity=None consumes one integer per draw: the scenarios as they are."""
    scs = tuple(random_scenario(np.random.default_rng(s), name=f"p{s}") for s in range(5))
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    pool = ScenarioPool(scs)
    assert [pool.draw(r1) for _ in range(9)] == [scs[int(r2.integers(5))] for _ in range(9)]


@pytest.mark.parametrize("bad", [[], "nope", {"coulomb": [-1.0, 0.5]},
                                 [{"level": "worn", "coulomb": [1.0, 2.0]}]])
def test_pool_refuses_a_bad_fidelity_spec(bad) -> None:
    """An empty mixture, an unknown level, a negative friction, a static range below the
    Coulomb range: ScenarioError at construction."""
    scs = (random_scenario(np.random.default_rng(0), name="p0"),)
    with pytest.raises(ScenarioError):
        ScenarioPool(scs, fidelity=bad)
