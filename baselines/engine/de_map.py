"""Differential evolution's population evaluated through an executor (scipy's ``workers=``).

    res = differential_evolution(PointObjective(evaluate, name, keys, episodes, tp), ...,
                                 workers=RecordingMap(executor), updating="deferred")

scipy calls ``workers(func, population)`` once per generation (``updating="deferred"``);
:class:`RecordingMap` runs that map on the executor, one population member per task (its
gain set on every training episode: a few seconds), and keeps each member's log-gains
and objective in the order scipy gave them, which is what the tuning report needs (the
best point, the best J after each generation, the number of evaluations).  The objective
is a picklable object holding the evaluation function and its data (episodes as data, not
environments), so a worker process or a Ray actor can run it.  A member's J does not
depend on which others share its batch (the compiled loop runs every episode on its own),
so the optimiser's path equals the vectorised in-process run bit for bit
(tests/baselines/test_executors.py).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from baselines.engine.executors import Executor


class PointObjective:
    """J of one point ``x`` (log-gains, in the order of ``keys``): ``evaluate(name,
    [gains], episodes, tp)[0]["J"]``."""

    def __init__(self, evaluate: Callable[..., list[dict[str, Any]]], name: str,
                 keys: Sequence[str], episodes: Sequence[Any], tp: Any) -> None:
        self.evaluate, self.name, self.keys = evaluate, name, list(keys)
        self.episodes, self.tp = list(episodes), tp

    def gains(self, x: np.ndarray) -> dict[str, float]:
        return {k: float(np.exp(v)) for k, v in zip(self.keys, x, strict=True)}

    def __call__(self, x: np.ndarray) -> float:
        return float(self.evaluate(self.name, [self.gains(x)], self.episodes, self.tp)[0]["J"])


class RecordingMap:
    """A ``workers=`` map for scipy that runs on ``executor`` and records every (point, J)."""

    def __init__(self, executor: Executor, desc: str | None = None) -> None:
        self.executor, self.desc = executor, desc
        self.points: list[np.ndarray] = []
        self.values: list[float] = []
        self.best_after_call: list[float] = []

    def __call__(self, func: Callable[[np.ndarray], float], xs: Iterable[np.ndarray]
                 ) -> list[float]:
        pts = [np.array(x, dtype=float) for x in xs]
        vals = [float(v) for v in self.executor.map(func, pts, desc=self.desc)]
        self.points += pts
        self.values += vals
        self.best_after_call.append(min(self.values))
        return vals


__all__ = ["PointObjective", "RecordingMap"]
