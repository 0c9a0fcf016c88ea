"""The agent of a run directory as a policy: whatever trained it, an object with SB3's
``predict(obs, state, episode_start, deterministic)`` (what the leaderboard scores), loaded by
the engine's one loader of a run (:func:`baselines.engine.policies.load_run`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from baselines.engine.policies import load_run


def _load_bc(stem: Path) -> Any:
    """A behaviour-cloning run's model (:mod:`baselines.rl.offline`: ``model.pt``)."""
    from baselines.rl.offline import BCPolicy

    return BCPolicy.load(stem.with_suffix(".pt"))


LOADERS = {"bc": _load_bc}
"""The algorithms of this floor that the engine's loader does not know (run.json's algo)."""


def load_policy(run: Path, which: str = "final") -> Any:
    """The agent of a ``train.py`` run directory (or a shipped one, or a behaviour-cloning
    run of :mod:`baselines.rl.offline`): an object with SB3's ``predict(obs, state,
    episode_start, deterministic)`` (a frame-stacked agent wrapped to stack its own
    observations).  ``which``: ``final`` (model) or ``best`` (best_model, the best on
    validation).  A shipped run is checked against its folder's checksums first."""
    return load_run(Path(run), which, loaders=LOADERS).obj


__all__ = ["LOADERS", "load_policy"]
