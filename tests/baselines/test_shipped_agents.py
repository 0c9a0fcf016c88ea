"""The agents shipped in baselines/rl/trained load and score with the leaderboard's one command
(a run directory each: the slimmed model, its run.json and its validation curve); trained/
holds only agents whose measured numbers beat their base and are admissible, the others sit
in baselines/rl/retired and load the same way."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from baselines.rl import leaderboard
from baselines.rl.agents import ALGOS
from baselines.rl.policies import load_policy
from controllers import registry

TRAINED = Path(__file__).resolve().parents[2] / "baselines" / "rl" / "trained"
RUNS = sorted(p for p in TRAINED.iterdir() if p.is_dir()) if TRAINED.is_dir() else []
RETIRED = Path(__file__).resolve().parents[2] / "baselines" / "rl" / "retired"
RETIRED_RUNS = sorted(p for p in RETIRED.iterdir() if p.is_dir()) if RETIRED.is_dir() else []
"""Kept, not shipped (retired/README.md): still loadable, so still checked as runs."""
KEPT = RUNS + RETIRED_RUNS
pytestmark = pytest.mark.stored
"""Reads stored files: also run in the perturbed-math lane (baselines.engine.portability)."""


def test_there_are_shipped_agents() -> None:
    assert RUNS, f"no agents in {TRAINED}"


@pytest.mark.parametrize("run", KEPT, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_shipped_agent_is_a_complete_run(run: Path) -> None:
    meta = json.loads((run / "run.json").read_text())
    assert meta["timesteps_done"] >= meta["timesteps"] > 0
    if meta["algo"] == "bc":  # behaviour cloning (baselines/rl/offline.py)
        assert load_policy(run).predict(np.zeros(25))[0].shape == (4,)
        assert (run / "losses.csv").read_text().startswith("epoch,mse")
        return
    model = ALGOS[meta["algo"]].load(run / "model.zip", device="cpu")
    # the final model, or the validation's best checkpoint (ship --which best) at its step
    assert model.num_timesteps == meta.get("shipped_model", {}).get("timesteps",
                                                                    meta["timesteps_done"])
    header = (run / "evaluations.csv").read_text().splitlines()[0]
    assert header.startswith("timesteps,mean_itae_charged")


@pytest.mark.parametrize("run", KEPT, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_shipped_agent_pins_every_gain_of_its_base(run: Path) -> None:
    """The base (or the cloned expert) is pinned whole: a later tuning of any gain of the
    registry's law, loop gains included, leaves the agent's base as it was trained."""
    meta = json.loads((run / "run.json").read_text())
    law = meta["expert"] if meta["base"] == "none" else meta["base"]
    pins = meta.get("expert_gains") or meta["env_kwargs"]["base_gains"]
    assert set(pins) == set(registry.gain_vector(law)), (run.name, sorted(pins))
    assert registry.gain_vector(law, **pins) == pins  # the pins build the law as pinned


def test_the_leaderboard_scores_a_shipped_agent(tmp_path: Path) -> None:
    run = RUNS[0]
    meta = json.loads((run / "run.json").read_text())
    base, kw = meta["base"], meta["env_kwargs"]
    torque = kw.get("injection", "torque") == "torque"
    reach = kw["residual_scale"] * (30.0 if torque else 1.0)  # |r| <= α (τ_max = 30 N m)
    assert leaderboard.main(["--agents", str(run), "--n", "3", "--out", str(tmp_path),
                             "--fault-free-per-path", "1"]) == 0
    recs = json.loads((tmp_path / "records.json").read_text())
    assert len(recs) == 6 and {r["run"] for r in recs} == {str(run)}
    assert all(r["itae"] is not None and math.isfinite(r["itae"]) for r in recs)
    alone = [r["residual_rms"] for r in recs if r["policy"] == f"{base} alone"]
    agent = [r["residual_rms"] for r in recs if r["policy"] != f"{base} alone"]
    assert alone == [0.0] * 3 and all(0.0 < v <= reach for v in agent)
    assert {r["residual_unit"] for r in recs} == {"N m" if torque else "rad/s^2"}
    # the engine's records: the command moves (chatter) for the agent and its base alike
    assert all(r["chatter"] is not None and r["chatter"] > 0.0 for r in recs)
    md = (tmp_path / "leaderboard.md").read_text()
    assert f"## {run.name}" in md and f"{base} alone (baseline)" in md
    assert (tmp_path / "learning_curves.png").stat().st_size > 0
    # the chattering rule: agent and base judged on fault-free episodes, the flag ranked
    assert all(r["chatter"] >= 0 for r in recs) and "chatter_budget" in recs[0]
    adm = json.loads((tmp_path / "admissibility.json").read_text())[run.name]
    assert adm["agent"]["n_judged"] == adm["base"]["n_judged"] == 3
    flag = adm["agent"]["admissible"]
    assert flag == (adm["agent"]["statistic"] <= 1.0)  # the tuning's quantile rule
    assert ("Inadmissible" in md) == (not flag) and "## Ranking" in md


def test_ctc_agents_are_deployed_behind_the_filter() -> None:
    """The recipe's smoothness term (residual.yml: deploy_env_kwargs) reaches the scoring,
    for every kept PPO agent on CTC: the shipped ones on the registry's CTC and the retired
    ones on the former gains (retired/README.md)."""
    ctc = [r for r in KEPT if json.loads((r / "run.json").read_text())["base"] == "ctc"
           and json.loads((r / "run.json").read_text())["algo"] == "ppo"]
    assert ctc
    for run in ctc:
        kw = leaderboard.run_env_kwargs(json.loads((run / "run.json").read_text()))
        assert kw["residual_filter"] == 0.2 and "scenario" not in kw


def test_ranking_puts_inadmissible_agents_apart() -> None:
    """An admissible agent with a worse ratio ranks above an inadmissible better one."""
    def row(name: str, ratio: float, ok: bool) -> dict:
        a = {"median_chatter": 0.01, "max_chatter": 0.02, "max_ratio": 0.5 if ok else 3.0,
             "admissible": ok}
        return {"agent": name, "ratio": ratio, "low": ratio, "high": ratio, "wins": 1,
                "losses": 0, "n": 1, "lost": 0, "lost_base": 0,
                "adm": {"agent": a, "base": a, "vs_base": 1.0}}

    md = leaderboard.ranking_markdown([row("chatty", 0.1, False), row("smooth", 0.5, True)])
    ranked, apart = md.split("Inadmissible")
    assert "| 1 | smooth |" in ranked and "chatty" not in ranked and "chatty" in apart


@pytest.mark.parametrize("folder", [TRAINED, RETIRED], ids=lambda p: p.name)
def test_the_index_lists_every_run_and_each_verifies(folder: Path) -> None:
    from baselines.engine.integrity import build_index, verify_run

    runs = [r for r in KEPT if r.parent == folder]
    index = json.loads((folder / "index.json").read_text())
    assert sorted(index["runs"]) == [r.name for r in runs]
    # current: re-indexing (its numbers kept) would change nothing
    assert index == build_index(folder, previous=index)
    assert all(verify_run(r) for r in runs)


def test_trained_holds_only_agents_that_beat_their_base_and_are_admissible() -> None:
    """The shelf's rule, on the numbers the index carries (documented full runs: its
    measured_at, each agent's ``at``): every shipped agent's paired ratio to its base has CI
    upper < 1 and it is admissible by the rule every analytic law is held to (the chattering
    rule's quantile statistic <= 1, where recorded; its worst episode is reported, not
    ruled: the registry's CTC alone reaches 1.03x the budget on one); nothing but those
    agents and the index is in trained/."""
    index = json.loads((TRAINED / "index.json").read_text())
    for at in index["measured_at"].values():
        assert {"doc", "command", "commit"} <= set(at)
    for run in RUNS:
        m = index["runs"][run.name]["measured"]
        assert m["at"] in index["measured_at"], (run.name, m["at"])
        low, high = m["ratio_ci"]
        assert low <= m["ratio"] <= high < 1.0, (run.name, m)
        assert m["admissible"] is True, (run.name, m)
        assert m["rule_statistic"] is None or m["rule_statistic"] <= 1.0, (run.name, m)
        low, high = m["heldout_ci"]  # unseen random scenarios (baselines.score)
        assert low <= m["heldout_ratio"] <= high < 1.0, (run.name, m)
        assert m["heldout_better_worse"][0] > m["heldout_better_worse"][1], (run.name, m)
        assert m["ships"] is True and m["base"], run.name
    assert sorted(p.name for p in TRAINED.iterdir()) == sorted(["index.json",
                                                                *(r.name for r in RUNS)])


@pytest.mark.slow
@pytest.mark.stored
def test_the_quick_subset_scores_every_shipped_agent_as_its_index_says(tmp_path: Path) -> None:
    """Every agent of trained/ on the leaderboard's quick subset (baselines.rl.shelf
    QUICK_ARGS), here: its median per-episode ratio to its base equals the index's
    ``quick_ratio`` within the cross-machine tolerance.  Each episode's ITAE* may move by
    t = TOLERANCE["episode_itae_star"] on another CPU, so a ratio by (1 + t) / (1 - t), and a
    median of ratios that each stay within that factor stays within it too."""
    from baselines.engine.portability import TOLERANCE
    from baselines.rl import shelf

    index = json.loads((TRAINED / "index.json").read_text())["runs"]
    got = shelf.measure_quick(RUNS, tmp_path)
    t = TOLERANCE["episode_itae_star"]
    factor = (1.0 + t) / (1.0 - t)
    assert sorted(got) == sorted(r.name for r in RUNS)
    for run in RUNS:
        want = index[run.name]["measured"]["quick_ratio"]
        assert want is not None, f"{run.name}: no quick_ratio (python -m baselines.rl.shelf " \
                                 "--measure-quick)"
        assert want / factor <= got[run.name] <= want * factor, (run.name, got[run.name], want)


def test_retired_agents_fail_the_rule_and_are_documented() -> None:
    """Every retired agent's numbers fail the shelf's rule (else it would ship), its index
    entry says why, and the folder's README names it."""
    from baselines.rl import shelf

    index = json.loads((RETIRED / "index.json").read_text())
    readme = (RETIRED / "README.md").read_text()
    assert RETIRED_RUNS
    for run in RETIRED_RUNS:
        m = index["runs"][run.name]["measured"]
        assert not (m["ratio_ci"][1] < 1.0 and m["admissible"]), (run.name, m)
        assert m["ships"] is False and m["why"], run.name
        assert f"| {run.name} |" in readme, run.name
    # the indexes carry shelf.MEASURED as it is (python -m baselines.rl.shelf wrote them)
    for folder in (TRAINED, RETIRED):
        got = json.loads((folder / "index.json").read_text())["runs"]
        assert {k: v["measured"] for k, v in got.items()} == \
            {k: shelf.MEASURED[k].to_json() for k in got}
    assert shelf.misplaced() == []


def test_reindexing_keeps_the_measured_numbers(tmp_path: Path) -> None:
    """Shipping into the folder re-indexes it (ship.py): the checksums are rewritten, the
    numbers recorded for the runs still there are kept, a removed run's go with it."""
    import shutil

    from baselines.engine.integrity import write_index

    folder = tmp_path / "trained"
    for r in RUNS[:2]:
        shutil.copytree(r, folder / r.name)
    shutil.copy(TRAINED / "index.json", folder / "index.json")
    write_index(folder)
    got = json.loads((folder / "index.json").read_text())
    want = json.loads((TRAINED / "index.json").read_text())
    assert sorted(got["runs"]) == [r.name for r in RUNS[:2]]
    assert got["measured_at"] == want["measured_at"]
    for r in RUNS[:2]:
        assert got["runs"][r.name] == want["runs"][r.name]


def test_a_damaged_or_unlisted_shipped_run_is_refused_and_a_users_own_run_loads(
        tmp_path: Path) -> None:
    import shutil

    from baselines.engine import PolicyError, resolve_policy
    from baselines.engine.integrity import IntegrityError, verify_run

    shipped = tmp_path / "trained"
    run = shipped / "ppo_anfitsm_s0"
    shutil.copytree(TRAINED / "ppo_anfitsm_s0", run)
    shutil.copy(TRAINED / "index.json", shipped / "index.json")
    assert verify_run(run)
    blob = bytearray((run / "model.zip").read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (run / "model.zip").write_bytes(bytes(blob))
    with pytest.raises(PolicyError, match="differ from the shipped checksums.*model.zip"):
        resolve_policy(str(run))
    with pytest.raises(IntegrityError, match="model.zip"):
        load_policy(run)
    shutil.copytree(TRAINED / "ppo_anfitsm_s8", shipped / "unlisted")
    with pytest.raises(IntegrityError, match="does not list it"):
        verify_run(shipped / "unlisted")
    own = tmp_path / "my_run"  # no index beside it: a user's own run, loaded as it is
    shutil.copytree(TRAINED / "ppo_anfitsm_s16", own)
    assert not verify_run(own)
    assert resolve_policy(str(own)).kind == "residual"


def _one_run_per_base() -> list[Path]:
    """One run per base, the retired folder's too (its CTC base must still be the one its
    agents were trained on, for docs/rl.md's tables to reproduce)."""
    seen: dict[str, Path] = {}
    for r in KEPT:
        meta = json.loads((r / "run.json").read_text())
        if meta["base"] != "none" and meta.get("base_itae"):
            seen.setdefault(meta["base"], r)
    return list(seen.values())


@pytest.mark.slow
@pytest.mark.parametrize("run", _one_run_per_base(), ids=lambda p: p.name)
def test_a_shipped_agents_base_scores_as_when_it_was_trained(run: Path) -> None:
    """The base an agent sits on is the one it was trained on, whatever the registry's gains
    are now: the pinned base alone reproduces the ITAE* recorded at training time
    (run.json's base_itae, another machine: within the portable tolerance of one episode).
    Tuning a law's loop gains (M~, mu, c1, c2, zeta) moves that law's figures by far more."""
    import dataclasses

    from baselines.engine.portability import TOLERANCE
    from baselines.rl.train import base_itae
    from baselines.suites.benchmark import PATHS, load_suite

    meta = json.loads((run / "run.json").read_text())
    by = {e.id: e for e in load_suite(check=False).episodes}
    eps = [by[i] for i in sorted(meta["base_itae"])[:4]]
    traj = {k: (list(v) if isinstance(v, tuple) else v)
            for k, v in dataclasses.asdict(PATHS[eps[0].path]).items()}
    got = base_itae(meta["base"], {**meta["env_kwargs"], "trajectory": traj,
                                   "scenario": "paper"}, eps)
    want = np.array([meta["base_itae"][e.id] for e in eps])
    np.testing.assert_allclose(got, want, rtol=TOLERANCE["episode_itae_star"])
