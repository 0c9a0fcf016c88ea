"""The sim-to-sim gap table (baselines/rl/gap.py): an agent and its base alone on each plant
fidelity level, on the same held-out episodes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from baselines.rl.gap import gap_rows, markdown
from baselines.rl.leaderboard import score_run

RUN = Path(__file__).resolve().parents[2] / "baselines/rl/trained/ppo_anfitsm_s0"
pytestmark = pytest.mark.stored
"""Reads stored files: also run in the perturbed-math lane (baselines.engine.portability)."""


def test_each_level_scores_the_agent_and_its_base_on_that_plant() -> None:
    rows = gap_rows([RUN], ["ideal", "worn"], n=2)
    ideal, worn = rows
    assert (ideal["level"], worn["level"]) == ("ideal", "worn")
    assert ideal["trained_on"] == "ideal" and ideal["n"] == worn["n"] == 2
    # the ideal row is the leaderboard's own scoring of the agent (no fidelity given)
    base_name, recs, _ = score_run(RUN, "final", 2)
    base = [r.itae_star for r in recs if r.policy == base_name]
    agent = [r.itae_star for r in recs if r.policy != base_name]
    assert ideal["base_median"].estimate == np.median(base)
    assert ideal["median"].estimate == np.median(agent)
    # another plant moves both the base's and the agent's episodes
    assert worn["base_median"].estimate != ideal["base_median"].estimate
    assert worn["median"].estimate != ideal["median"].estimate
    md = markdown(rows)
    assert md.count("| ppo_anfitsm_s0 | ideal |") == 2 and "| worn |" in md


def test_an_agent_against_another_is_paired_episode_by_episode(tmp_path: Path) -> None:
    """--against: the ratio is median ITAE*(agent) / median ITAE*(other) over the same
    episodes, on the level's plant, as each agent's own leaderboard scoring gives them."""
    import json

    from baselines.rl.gap import main

    other = RUN.with_name("ppo_anfitsm_s8")
    assert main(["--agents", str(RUN), "--against", str(other), "--levels", "worn", "--n", "2",
                 "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "gap.json").read_text())
    (row,) = doc["paired"]
    mine, theirs = ({r.scenario: r.itae_star for r in score_run(run, "final", 2,
                                                              deploy={"fidelity": "worn"})[1]
                     if "+" in r.policy} for run in (RUN, other))
    assert sorted(mine) == sorted(theirs) and row["n"] == 2 and row["level"] == "worn"
    want = np.median(list(mine.values())) / np.median([theirs[k] for k in mine])
    assert row["ratio"]["estimate"] == pytest.approx(want, rel=1e-12)
    assert row["wins"] + row["losses"] <= 2
    assert "| ppo_anfitsm_s0 | ppo_anfitsm_s8 | worn | 2 |" in (tmp_path / "gap.md").read_text()
    with pytest.raises(SystemExit):
        main(["--agents", str(RUN), "--against", str(RUN), str(RUN), "--out", str(tmp_path)])
