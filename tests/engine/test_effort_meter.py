"""The vector loop's EffortMeter: its fast path (every episode running: plain array sums)
and its masked path (some episodes ended) give the same measures, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from support import SHORT

from baselines.engine import loop, resolve_policy
from baselines.suites.benchmark import load_suite
from controllers.registry import make_controller

KICK = (100, 400, 10**9, 700, 1200, 10**9)
"""Control period from which each episode is pushed to the torque limit (never: 10**9)."""


class Kicked:
    """CTC, except that episode i gets the full positive torque from period KICK[i] on: the
    batch's episodes are lost at different times, two run to the end."""

    def __init__(self) -> None:
        self.inner, self.kick, self.k = make_controller("ctc"), np.asarray(KICK), 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if episode_start is not None and np.all(episode_start):
            self.k = 0
        a, state = self.inner.predict(obs, state)
        a = np.array(a)
        a[self.k >= self.kick] = 1.0
        self.k += 1
        return a, state


def _meter_of_run(monkeypatch: pytest.MonkeyPatch, fast: bool) -> tuple[loop.EffortMeter,
                                                                         int, list]:
    """The EffortMeter of one run_vector of Kicked (``fast`` False: the masked path every
    period), how many periods took the fast path, and the records."""
    made: list[loop.EffortMeter] = []
    taken = [0]

    class Meter(loop.EffortMeter):
        def __init__(self, *a, **kw) -> None:
            super().__init__(*a, **kw)
            made.append(self)

        def _all_running(self, batch) -> bool:
            ok = fast and super()._all_running(batch)
            taken[0] += ok
            return ok

    monkeypatch.setattr(loop, "EffortMeter", Meter)
    eps = load_suite(check=False).select(split="test", track="recoverable")[:len(KICK)]
    recs = loop.run_vector(resolve_policy(Kicked(), name="kicked"), eps, SHORT)
    (meter,) = made
    return meter, taken[0], recs


def test_fast_and_masked_paths_are_bit_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    fast, n_fast, recs = _meter_of_run(monkeypatch, fast=True)
    masked, n_masked, _ = _meter_of_run(monkeypatch, fast=False)
    lost_at = [r.lost_at for r in recs]
    # the batch is what the test needs: losses at four different times, two full runs,
    # and the fast path taken up to the first loss only
    assert len({t for t in lost_at if t is not None}) == 4 and lost_at.count(None) == 2
    assert n_masked == 0 and 0 < n_fast < fast.k.max()
    for name in ("tv", "nlim", "prev", "k", "lost_k", "active", "task_sums", "last_true"):
        a, b = getattr(fast, name), getattr(masked, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert a.tobytes() == b.tobytes(), name
