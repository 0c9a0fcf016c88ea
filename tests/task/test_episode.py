"""EpisodeBatch's argument checks: bad calls fail loudly and change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from schonflies_env.sim.scenario import named_scenario
from schonflies_env.task.episode import EpisodeBatch
from schonflies_env.task.trajectory import TrajectoryConfig

SHORT = TrajectoryConfig(motion_time=0.2, dwell_start=0.01, dwell_end=0.01)


@pytest.fixture()
def batch() -> EpisodeBatch:
    b = EpisodeBatch([named_scenario("nominal")] * 3, trajectory=SHORT, parallel=False)
    b.reset()
    return b


@pytest.mark.parametrize("periods", [0, -1, 2.5, True, 10**9])
def test_bad_periods_are_rejected_and_change_nothing(batch, periods):
    state, k = batch.plant.state.copy(), batch.k.copy()
    with pytest.raises(ValueError, match="periods"):
        batch.step(np.zeros((3, 4)), periods=periods)
    assert np.array_equal(batch.plant.state, state) and np.array_equal(batch.k, k)


@pytest.mark.parametrize("index", [[0, 0], [3], [-1], [[0, 1]]])
def test_bad_reset_index_is_rejected(batch, index):
    batch.step(np.zeros((3, 4)))
    k = batch.k.copy()
    with pytest.raises(ValueError, match="index"):
        batch.reset(index=index)
    assert np.array_equal(batch.k, k)
