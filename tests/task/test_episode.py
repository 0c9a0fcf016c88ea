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


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_steps_its_own_arrays(batch, how):
    """The serial step reaches its arrays through a table of addresses: a copy must build
    its own, so stepping it leaves the original untouched."""
    import copy
    import pickle

    batch.step(np.full((3, 4), 0.01))
    twin = copy.deepcopy(batch) if how == "deepcopy" else pickle.loads(pickle.dumps(batch))
    state, obs, out = batch.plant.state.copy(), batch.obs.copy(), batch.out.copy()
    twin.step(np.full((3, 4), -0.02), periods=5)
    assert np.array_equal(batch.plant.state, state) and np.array_equal(batch.obs, obs)
    assert np.array_equal(batch.out, out) and not np.array_equal(twin.plant.state, state)
    batch.step(np.full((3, 4), -0.02), periods=5)  # and the original steps as the copy did
    assert np.array_equal(batch.plant.state, twin.plant.state)
    assert np.array_equal(batch.out, twin.out)
