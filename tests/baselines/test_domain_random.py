"""Domain randomisation's model selection (baselines/rl/train.py): a run that draws its
training plants validates on plants drawn from the same mixture, one fixed draw per
validation episode; a run on the ideal plant validates there."""

from __future__ import annotations

import types
from pathlib import Path

import yaml

from baselines.rl.train import _episodes

ROOT = Path(__file__).resolve().parents[2]


def _section(fidelity: bool) -> dict:
    doc = yaml.safe_load((ROOT / "baselines/rl/configs/domain_random.yml").read_text())
    sec = dict(doc["ppo"], reward_normalisation="none", eval_scenarios=12)
    if not fidelity:
        sec.pop("train_fidelity")
    return sec


def test_validation_runs_on_the_training_plants_distribution() -> None:
    args = types.SimpleNamespace(base="ctc")
    _, _, entries, _ = _episodes(args, _section(True), {})
    again = _episodes(args, _section(True), {})[2]
    plants = [e.scenario.fidelity for e in entries]
    assert len(entries) == 12
    assert plants == [e.scenario.fidelity for e in again]  # one fixed draw
    kinds = {repr(p) for p in plants}
    assert len(kinds) > 3  # drawn ranges: not the three levels themselves
    ideal = _episodes(args, _section(False), {})[2]
    assert [e.id for e in ideal] == [e.id for e in entries]
    assert all(e.scenario.fidelity is None or e.scenario.fidelity.is_ideal for e in ideal)
    assert sum(p is not None and not p.is_ideal for p in plants) >= 6  # worn, industrial
