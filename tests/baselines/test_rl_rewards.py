"""The training reward's weights (baselines/rl/rewards.py): with a drawn plant, the base
alone's episode is worth -reward_scale on every plant, which is what the weights are for."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines.rl.rewards import PlantWeights, by_name
from baselines.rl.train import make_train_env, suite_scenarios
from baselines.suites.benchmark import PATHS
from schonflies_env.sim.families import ScenarioPool

C = 100.0


def _kwargs() -> dict:
    traj = {k: (list(v) if isinstance(v, tuple) else v)
            for k, v in dataclasses.asdict(PATHS["paper"]).items()}
    return {"agent_period": 10, "residual_scale": 0.3, "reward_scale": C, "trajectory": traj,
            "scenario": "paper", "base_gains": {"omega_n": 50.2, "zeta": 0.3}}


@pytest.mark.slow
def test_the_base_alone_returns_minus_the_scale_on_every_drawn_plant() -> None:
    """Zero residual for one episode on each of four sub-environments whose plants are drawn
    from the ideal and worn levels: each return is -C within float summation (the episode
    the weight was computed from is the episode the agent runs), although their unweighted
    returns differ by far more (the worn drive's base ITAE* is several times the ideal's)."""
    eps = suite_scenarios("train", "paper")[:6]
    kw = _kwargs()
    weigh = PlantWeights("ctc", kw, eps)
    pool = ScenarioPool(tuple(e.scenario for e in eps), fidelity=["ideal", "worn"])
    env = make_train_env("ctc", {**kw, "scenario": pool}, 4, seed=3, weights=weigh)
    env.reset()
    plants = [s.fidelity for s in env.get_attr("scenario")]
    assert len({repr(f) for f in plants}) > 1  # a check across plants, not of one plant
    ret, done = np.zeros(4), np.zeros(4, bool)
    while not done.all():
        _, r, d, infos = env.step(np.zeros((4, 4)))
        ret += np.where(done, 0.0, r)
        done |= d
    env.close()
    np.testing.assert_allclose(ret, -C, rtol=1e-6)


def test_fixed_weights_by_name_and_unknown_scenarios() -> None:
    eps = suite_scenarios("train", "paper")[:2]
    weigh = PlantWeights("ctc", _kwargs(), eps)
    other = dataclasses.replace(eps[0].scenario, name="not-in-the-pool")
    with pytest.raises(KeyError, match="not one of the pool"):
        weigh([other])
    fixed = by_name({eps[0].scenario.name: 2.0, eps[1].scenario.name: 0.5})
    np.testing.assert_array_equal(fixed([eps[1].scenario, eps[0].scenario]), [0.5, 2.0])
