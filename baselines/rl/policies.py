"""The agent of a run directory as a policy: whatever trained it, an object with SB3's
``predict(obs, state, episode_start, deterministic)`` (what the leaderboard scores)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from baselines.engine.integrity import verify_run
from baselines.rl.agents import ALGOS, FrameStacked


def load_policy(run: Path, which: str = "final") -> Any:
    """The agent of a ``train.py`` run directory (or a shipped one, or a behaviour-cloning
    run of :mod:`baselines.rl.offline`): an object with SB3's ``predict(obs, state,
    episode_start, deterministic)``.  ``which``: ``final`` (model) or ``best``
    (best_model, the best on validation)."""
    if which not in ("final", "best"):
        raise ValueError(f"which must be 'final' or 'best', got {which!r}")
    verify_run(Path(run))  # a shipped run: its files against the folder's checksums
    meta = json.loads((Path(run) / "run.json").read_text())
    stem = "model" if which == "final" else "best_model"
    algo = meta["algo"]
    if algo == "bc":
        from baselines.rl.offline import BCPolicy

        return BCPolicy.load(Path(run) / f"{stem}.pt")
    if algo not in ALGOS:
        raise ValueError(f"{run}: unknown algo {algo!r}; known: {sorted(ALGOS)} and 'bc'")
    model = ALGOS[algo].load(Path(run) / f"{stem}.zip", device="cpu")
    n_stack = int(meta.get("config", {}).get("frame_stack", 1) or 1)
    return FrameStacked(model, n_stack) if n_stack > 1 else model


__all__ = ["load_policy"]
