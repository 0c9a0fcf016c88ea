"""The held-out suite is disjoint from training, and the scorer pairs each agent with its
base on identical episodes (an untrained, zero-residual agent scores exactly its base)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from baselines import score as S
from baselines.rl import train
from baselines.rl.agents import env_kwargs_from_config
from baselines.suites.heldout import (
    HELD_OUT_FROM,
    HELDOUT_SEED0,
    TRAIN_SEED_END,
    VALIDATION_SEED0,
    check_training_seed,
    heldout_suite,
    training_scenarios,
    validation_suite,
)
from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv

ROOT = Path(__file__).resolve().parents[2]
SHORT = {"motion_time": 0.3, "dwell_start": 0.05, "dwell_end": 0.05}


def _key(sc) -> str:
    d = sc.to_dict()
    d.pop("name")
    return json.dumps(d, sort_keys=True)


def test_suites_are_seeded_and_reproducible() -> None:
    a, b = heldout_suite(5), heldout_suite(5)
    assert [_key(e.scenario) for e in a] == [_key(e.scenario) for e in b]
    assert [e.seed for e in a[:5]] == list(range(HELDOUT_SEED0, HELDOUT_SEED0 + 5))
    assert a[-1].id == "paper" and a[-1].scenario.faults[0].kind == "paper"
    assert [e.seed for e in validation_suite(3)] == [VALIDATION_SEED0 + i for i in range(3)]


def test_heldout_disjoint_from_training_and_validation() -> None:
    test = {_key(e.scenario) for e in heldout_suite(50)}
    val = {_key(e.scenario) for e in validation_suite(50)}
    assert len(test) == 51 and len(val) == 50 and not test & val
    for seed in range(4):  # the training streams of seeds 0..3, 200 episodes each
        train = {_key(s) for s in training_scenarios(seed, 200)}
        assert not train & test and not train & val
    # No training scenario is of the paper's fault kind.
    assert all(f.kind != "paper" for s in training_scenarios(0, 200) for f in s.faults)


def test_heldout_unseen_by_suite_trained_agents() -> None:
    """The suite's splits draw from seeds no held-out scenario uses, and the paper's fault
    (the held-out suite's last scenario) is in the suite's test split only."""
    from baselines.rl.train import TRAIN_SCENARIOS
    from baselines.suites.benchmark import load_suite

    assert set(HELD_OUT_FROM) == set(TRAIN_SCENARIOS)
    suite = load_suite()
    held = {e.seed for e in heldout_suite(50)}
    assert not held & {e.seed for e in suite.episodes}
    train = suite.select(split="train")
    assert all(f.kind != "paper" for e in train for f in e.scenario.faults)
    assert {e.split for e in suite.episodes if e.family == "paper"} == {"test"}
    keys = {_key(e.scenario) for e in heldout_suite(50)}
    assert not keys & {_key(e.scenario) for e in suite.select(split="train")}


def test_training_envs_draw_what_training_scenarios_says() -> None:
    """The disjointness argument's premise: sub-environment i of a training run seeded s
    draws training_scenarios(s + i, ...) episode after episode."""
    venv = SchonfliesSB3VecEnv(num_envs=2, base="ctc", scenario="random",
                               **env_kwargs_from_config({"trajectory": SHORT}))
    venv.seed(7)
    venv.reset()
    expect = [training_scenarios(7 + i, 2) for i in range(2)]
    assert [_key(s) for s in venv.get_attr("scenario")] == [_key(e[0]) for e in expect]
    done = np.zeros(2, dtype=bool)
    while not done.all():
        _, _, d, _ = venv.step(np.zeros((2, 4)))
        done |= d
    assert [_key(s) for s in venv.get_attr("scenario")] == [_key(e[1]) for e in expect]


def test_training_seed_ranges() -> None:
    check_training_seed(0, 8)
    check_training_seed(TRAIN_SEED_END - 4, 4)
    for seed, n in ((-1, 1), (TRAIN_SEED_END - 2, 4), (HELDOUT_SEED0, 1), (VALIDATION_SEED0, 1)):
        with pytest.raises(ValueError, match="reserved"):
            check_training_seed(seed, n)


def _fake_run(tmp_path: Path, base: str, base_gains: dict | None = None) -> Path:
    """A train.py run directory holding an untrained agent (zero residual)."""
    out = tmp_path / f"sac_{base}"
    out.mkdir()
    sec = train.load_config(train.DEFAULT_CONFIG, "sac", base)
    sec["policy_kwargs"]["net_arch"] = [8, 8]
    sec["env_kwargs"]["trajectory"] = SHORT
    sec["env_kwargs"]["scenario"] = "random"  # this held-out suite's training scenarios
    if base_gains is not None:
        sec["env_kwargs"]["base_gains"] = base_gains
    env = train.make_train_env(base, sec["env_kwargs"], 1, 0)
    model = train.build_model("sac", sec, env, 0, out)
    model.save(out / "model.zip")
    meta = {"algo": "sac", "base": base, "seed": 0, "timesteps": 0,
            "env_kwargs": sec["env_kwargs"], "segments": []}
    (out / "run.json").write_text(json.dumps(meta))
    return out


def test_score_pairs_agents_with_their_base(tmp_path: Path) -> None:
    run = _fake_run(tmp_path, "ctc")
    out = tmp_path / "heldout"
    assert S.main(["--agents", str(run), "--controllers", "ctc", "smc", "--n-scenarios", "2",
                   "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "heldout.csv").open()))
    assert len(rows) == 3 * 3  # (ctc, ctc + agent, smc) x (2 random + paper)
    by = {}
    for r in rows:
        by.setdefault(r["policy"], []).append(r)
    agent = [k for k in by if "+" in k][0]
    assert [r["scenario"] for r in by[agent]] == ["heldout-00", "heldout-01", "paper"]
    assert [r["seed"] for r in by[agent]] == [str(HELDOUT_SEED0), str(HELDOUT_SEED0 + 1),
                                          str(HELDOUT_SEED0 - 1)]
    # Zero residual: bit for bit the base's episodes (same scenarios, same environment).
    for a, b in zip(by[agent], by["CTC"], strict=True):
        for k in ("ITAE", "ITASE", "IASE", "lost", "ITAE_charged"):
            assert a[k] == b[k], (k, a, b)
    assert by["SMC"][0]["ITAE"] != by["CTC"][0]["ITAE"]
    md = (out / "heldout.md").read_text()
    assert "0/0" in md  # better/worse than its base on no scenario
    assert (out / "heldout.png").stat().st_size > 10_000
    doc = json.loads((out / "heldout.json").read_text())
    assert [e["seed"] for e in doc["suite"]] == [HELDOUT_SEED0, HELDOUT_SEED0 + 1,
                                                HELDOUT_SEED0 - 1]


def test_an_agent_on_pinned_gains_is_paired_with_that_base(tmp_path: Path) -> None:
    """A run whose base gains differ from the registry's is compared with those gains: its
    zero residual is bit for bit the pinned base, not the registry's CTC beside it."""
    run = _fake_run(tmp_path, "ctc", base_gains={"omega_n": 30.0, "zeta": 0.7})
    out = tmp_path / "heldout"
    assert S.main(["--agents", str(run), "--controllers", "ctc", "--n-scenarios", "1",
                   "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "heldout.csv").open()))
    by: dict[str, list] = {}
    for r in rows:
        by.setdefault(r["key"], []).append(r)
    pinned = [k for k in by if k.startswith("ctc@")]
    assert len(pinned) == 1 and {r["base"] for r in by[f"{run.name}:final"]} == {pinned[0]}
    for a, b in zip(by[f"{run.name}:final"], by[pinned[0]], strict=True):
        assert a["ITAE_charged"] == b["ITAE_charged"]
    assert [r["ITAE_charged"] for r in by["ctc"]] != [r["ITAE_charged"] for r in by[pinned[0]]]
    assert "0/0" in (out / "heldout.md").read_text()


def test_score_refuses_agents_trained_elsewhere(tmp_path: Path) -> None:
    run = _fake_run(tmp_path, "ctc")
    meta = json.loads((run / "run.json").read_text())
    meta["env_kwargs"]["scenario"] = "paper"
    (run / "run.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="would not be held out"):
        S.main(["--agents", str(run), "--n-scenarios", "1", "--out", str(tmp_path / "o")])
    with pytest.raises(ValueError, match="not a train.py run"):
        S.load_agent(tmp_path)


def test_score_deploys_an_agent_as_the_engine_loader_does(tmp_path: Path) -> None:
    """A run with ``deploy_env_kwargs`` (the residual filter it is deployed behind) is scored
    with them: the held-out policy is the engine's ``load_run`` policy, record for record."""
    import torch as th

    from baselines.engine import evaluate
    from baselines.engine.policies import load_run

    run = _fake_run(tmp_path, "ctc")
    model = S.load_run(run).obj
    with th.no_grad():  # a residual the filter changes (the untrained agent's is ~0)
        model.actor.mu.bias.fill_(0.5)
    model.save(run / "model.zip")
    meta = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**meta,
                                              "deploy_env_kwargs": {"residual_filter": 0.2}}))
    agent = S.load_agent(run)
    assert agent.env_kwargs["residual_filter"] == 0.2
    assert agent.policy.env_kwargs["residual_filter"] == 0.2
    suite = S.heldout_suite(1)[:1]
    S.score([agent], suite, progress=False)
    engine = evaluate(suite, [load_run(run)], progress=False, trajectory=agent.trajectory)
    key = ("itae_star", "itae", "itase", "iase", "lost", "chatter")
    assert [[getattr(r, k) for k in key] for r in agent.results] == \
        [[getattr(r, k) for k in key] for r in engine]
    (run / "run.json").write_text(json.dumps(meta))  # the same agent without the filter
    bare = S.load_agent(run)
    S.score([bare], suite, progress=False)
    assert bare.policy.env_kwargs["residual_filter"] == 0.0
    assert bare.results[0].chatter != agent.results[0].chatter
