"""Offline data: an analytic law's episodes as a Minari dataset that loads with
``minari.load_dataset`` and replays bit for bit, and a behaviour-cloning policy trained on
it that saves, loads and scores like the other agents."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("minari")
pytest.importorskip("h5py")


@pytest.fixture()
def dataset(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari")))
    from baselines.rl.datasets import build

    return build("ctc", "paper", n=2, quick=True)


def test_dataset_loads_and_replays(dataset) -> None:
    import gymnasium as gym
    import minari

    from baselines.rl.agents import env_kwargs_from_config
    from baselines.rl.datasets import QUICK_TRAJECTORY, dataset_id
    from baselines.rl.train import suite_scenarios
    from schonflies_env import ENV_ID

    ds = minari.load_dataset(dataset_id("ctc", "paper", quick=True))
    assert ds.total_episodes == 2
    suite = {e.id: e for e in suite_scenarios("train", "paper")}
    traj = env_kwargs_from_config({"trajectory": QUICK_TRAJECTORY})["trajectory"]
    for ep in ds.iterate_episodes():
        ids = {bytes(v).decode() for v in ep.infos["scenario"]}
        assert len(ids) == 1
        e = suite[ids.pop()]
        assert ep.observations.shape == (len(ep.actions) + 1, 25) == (2001, 25)
        assert ep.truncations[-1] and not ep.terminations.any()
        # the recorded actions, replayed on the same episode, give the same observations
        env = gym.make(ENV_ID, scenario=e.scenario, trajectory=traj)
        obs, _ = env.reset(seed=int(e.seed))
        assert np.array_equal(obs, ep.observations[0])
        rewards = []
        for t, a in enumerate(ep.actions):
            obs, r, *_ = env.step(a)
            assert np.array_equal(obs, ep.observations[t + 1])
            rewards.append(r)
        assert np.array_equal(np.array(rewards), ep.rewards)


def test_behaviour_cloning_trains_saves_and_scores(dataset, tmp_path: Path) -> None:
    from baselines.rl import offline
    from baselines.rl.datasets import dataset_id
    from baselines.rl.leaderboard import baseline_of
    from baselines.rl.policies import load_policy

    out = tmp_path / "bc"
    assert offline.main(["--dataset", dataset_id("ctc", "paper", quick=True), "--out",
                         str(out), "--epochs", "2", "--hidden", "16"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["algo"] == "bc" and meta["expert"] == "ctc" and meta["samples"] == 4000
    losses = [float(x.split(",")[1]) for x in (out / "losses.csv").read_text().split()[1:]]
    assert losses[1] < losses[0]
    policy = load_policy(out)
    obs = np.zeros((3, 25), dtype=np.float32)
    a, state = policy.predict(obs, None, np.ones(3, bool), True)
    assert a.shape == (3, 4) and state is None and np.all(np.abs(a) <= 1)
    again = load_policy(out).predict(obs[0])[0]
    assert np.allclose(again, a[0], rtol=1e-5, atol=1e-7)  # one row or a batch
    name, expert = baseline_of(meta)
    assert name == "ctc (expert)" and hasattr(expert, "predict")
