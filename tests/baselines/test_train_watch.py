"""Training a user can watch, and the partially observable agents: the periodic validation
logs the ratio to the base and the chattering (evaluations.csv and TensorBoard), the early
stop ends a run on a plateau, and a frame-stacked and a recurrent PPO train and score with
their memory carried across the episode."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from support import config_section

from baselines.rl.agents import ALGOS, FrameStacked
from baselines.rl.policies import load_policy

ROOT = Path(__file__).resolve().parents[2]
SHORT_TRAJECTORY = {"motion_time": 0.3, "dwell_start": 0.05, "dwell_end": 0.05}


def tiny_ppo(path: Path, algo: str = "ppo", **extra) -> Path:
    sec = config_section("ppo", SHORT_TRAJECTORY)
    sec.pop("per_base", None)
    sec.update(n_envs=2, n_steps=100, batch_size=100, n_epochs=1, eval_freq=200,
               eval_scenarios=2, checkpoint_freq=100_000, **extra)
    sec["policy_kwargs"]["net_arch"] = [16, 16]
    if "frame_stack" in extra:
        sec["policy_kwargs"]["features_extractor_class"] = \
            "baselines.rl.agents:StackedResidualFeatures"
    if algo == "recurrentppo":
        sec["policy"] = "MlpLstmPolicy"
        sec["policy_kwargs"].update(lstm_hidden_size=16, n_lstm_layers=1)
        sec["policy_kwargs"].pop("ortho_init", None)
    path.write_text(yaml.safe_dump({algo: sec}))
    return path


def train(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "train.py"), "--base", "ctc",
                           "--no-progress", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def test_validation_logs_ratio_and_chatter_and_early_stop_ends_a_plateau(tmp_path: Path):
    """With patience 1 the run stops at the first evaluation that does not improve the
    ratio; the step-0 row is the base alone (ratio exactly 1); TensorBoard has the tags."""
    cfg = tiny_ppo(tmp_path / "c.yml", learning_rate=0.0)  # lr 0: the policy never moves
    out, tb = tmp_path / "run", tmp_path / "tb"
    p = train(["--config", str(cfg), "--timesteps", "4000", "--out", str(out),
               "--early-stop", "1", "--tensorboard-log", str(tb)])
    assert p.returncode == 0, p.stderr[-3000:]
    rows = list(csv.DictReader((out / "evaluations.csv").open()))
    assert float(rows[0]["ratio_to_base"]) == 1.0  # the untrained agent is its base
    assert all(float(r["chatter_mean"]) >= 0 for r in rows)
    assert len(rows[0]["per_scenario_chatter"].split()) == 2
    meta = json.loads((out / "run.json").read_text())
    assert meta["early_stopped"] == meta["timesteps_done"] < 4000
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ev = EventAccumulator(str(next(tb.rglob("events.out.tfevents.*")).parent))
    ev.Reload()
    assert {"eval/ratio_to_base", "eval/chatter_mean"} <= set(ev.Tags()["scalars"])


def test_frame_stack_state_is_the_last_n_observations() -> None:
    """FrameStacked keeps what VecFrameStack would feed the model: zeros before the first
    observation, the newest last, and a restart where episode_start is set."""
    seen = []

    class Echo:
        def predict(self, obs, deterministic=True):
            seen.append(np.array(obs))
            return np.zeros((obs.shape[0], 4)), None

    fs = FrameStacked(Echo(), 3)
    o = [np.full((2, 29), float(i)) for i in range(1, 5)]
    _, st = fs.predict(o[0], None, np.ones(2, bool))
    _, st = fs.predict(o[1], st, np.zeros(2, bool))
    _, st = fs.predict(o[2], st, np.array([False, True]))
    assert np.array_equal(seen[1][0], np.r_[np.zeros(29), o[0][0], o[1][0]])
    assert np.array_equal(seen[2][0], np.r_[o[0][0], o[1][0], o[2][0]])
    assert np.array_equal(seen[2][1], np.r_[np.zeros(58), o[2][1]])


@pytest.mark.parametrize("algo,extra", [("ppo", {"frame_stack": 3}), ("recurrentppo", {})])
def test_partially_observable_agents_train_and_score(tmp_path: Path, algo: str, extra) -> None:
    """A frame-stacked PPO and a RecurrentPPO train through train.py, load as policies and
    score with the leaderboard's scoring; the recurrent one carries its LSTM state: reset
    at every step it scores differently."""
    from baselines.rl.scoring import score_episodes

    cfg = tiny_ppo(tmp_path / "c.yml", algo, **extra)
    out = tmp_path / "run"
    p = train(["--algo", algo, "--config", str(cfg), "--timesteps", "400", "--out", str(out),
               "--no-initial-eval"])
    assert p.returncode == 0, p.stderr[-3000:]
    policy = load_policy(out)
    meta = json.loads((out / "run.json").read_text())
    import dataclasses

    from baselines.suites.heldout import validation_suite

    # the validation episodes on the training run's own reference (path None)
    eps = [dataclasses.replace(e, path=None) for e in validation_suite(2)]
    kw = {**meta["env_kwargs"], "scenario": "random"}
    res = score_episodes(policy, "ctc", kw, eps)
    assert all(np.isfinite(r["itae_charged"]) and r["chatter"] >= 0 for r in res)
    if algo == "recurrentppo":
        model = ALGOS[algo].load(out / "model.zip", device="cpu")
        with __import__("torch").no_grad():  # an LSTM that matters: scale its input weights
            for name, w in model.policy.lstm_actor.named_parameters():
                if "weight_ih" in name:
                    w.mul_(50.0)
            model.policy.action_net.weight.normal_(0, 1.0)

        class Forgetful:  # the same policy with its state reset at every step
            def predict(self, obs, state=None, episode_start=None, deterministic=True):
                return model.predict(obs, None, np.ones(len(obs), bool), deterministic)

        carried = score_episodes(model, "ctc", kw, eps)
        forgot = score_episodes(Forgetful(), "ctc", kw, eps)
        assert [r["itae_charged"] for r in carried] != [r["itae_charged"] for r in forgot]
