"""The agents shipped in baselines/rl/trained load and score with the leaderboard's one command
(a run directory each: the slimmed model, its run.json and its validation curve)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from baselines.rl import leaderboard
from baselines.rl.agents import ALGOS

TRAINED = Path(__file__).resolve().parents[2] / "baselines" / "rl" / "trained"
RUNS = sorted(p for p in TRAINED.iterdir() if p.is_dir()) if TRAINED.is_dir() else []


def test_there_are_shipped_agents() -> None:
    assert RUNS, f"no agents in {TRAINED}"


@pytest.mark.parametrize("run", RUNS, ids=lambda p: p.name)
def test_a_shipped_agent_is_a_complete_run(run: Path) -> None:
    meta = json.loads((run / "run.json").read_text())
    assert meta["timesteps_done"] >= meta["timesteps"] > 0
    model = ALGOS[meta["algo"]].load(run / "model.zip", device="cpu")
    assert model.num_timesteps == meta["timesteps_done"]
    header = (run / "evaluations.csv").read_text().splitlines()[0]
    assert header.startswith("timesteps,mean_itae_charged")


def test_the_leaderboard_scores_a_shipped_agent(tmp_path: Path) -> None:
    run = next(r for r in RUNS if json.loads((r / "run.json").read_text())["base"] == "ctc")
    assert leaderboard.main(["--agents", str(run), "--n", "3", "--out", str(tmp_path)]) == 0
    recs = json.loads((tmp_path / "records.json").read_text())
    assert len(recs) == 6 and {r["run"] for r in recs} == {str(run)}
    assert all(r["itae"] is not None and math.isfinite(r["itae"]) for r in recs)
    # the engine's records: the agent's command moves (chatter), its base's as measured alone
    assert all(r["chatter"] is not None and r["chatter"] > 0.0 for r in recs)
    assert {r["policy_kind"] for r in recs} == {"compiled", "residual"}
    md = (tmp_path / "leaderboard.md").read_text()
    assert f"## {run.name}" in md and "ctc alone (baseline)" in md
    assert (tmp_path / "learning_curves.png").stat().st_size > 0
