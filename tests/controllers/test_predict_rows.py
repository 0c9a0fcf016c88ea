"""The batched law loop (TDE laws in a loop of their own, row views without reference
counts) gives the bits of the generic per-row law, for every law, offsets and restarts."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

import controllers.kernels as CK
from controllers import make_controller
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv
from schonflies_env.robot import kernels as K
from schonflies_env.task.trajectory import TrajectoryConfig

SHORT = TrajectoryConfig(motion_time=0.2, dwell_start=0.01, dwell_end=0.01)


@njit(cache=False)
def _per_row(kind, OBS, MEM, START, INIT, g, p, ws, OFF, TAU, ACT):
    """The law row by row through the generic dispatch (law_row_accel)."""
    W = K.new_model_scratch()
    for n in range(OBS.shape[0]):
        if START[n]:
            for c in range(INIT.shape[0]):
                MEM[n, c] = INIT[c]
        CK.law_row_accel(kind, OBS[n], MEM[n], g, p, ws, W, OFF[n], TAU[n])
        CK.action_row(TAU[n], g, ACT[n])


@pytest.mark.parametrize("name", ["anfitsm", "jin", "smc", "ctc", "ismc", "pidctc", "pid"])
def test_batched_law_equals_the_per_row_law(name) -> None:
    c = make_controller(name)
    n = 64
    venv = SchonfliesFTCVectorEnv(n, scenario="random", trajectory=SHORT)
    obs, _ = venv.reset(seed=3)
    rng = np.random.default_rng(0)
    mem = c.initial_state(n)
    for k in range(40):
        off = rng.normal(0.0, 5.0, (n, 4)) if k % 2 else np.zeros((n, 4))
        start = rng.random(n) < 0.05
        outs = []
        for run in ("predict_rows_accel", "parallel", "per_row"):
            m, tau, act = mem.copy(), np.empty((n, 4)), np.empty((n, 4))
            args = (c.law_kind, obs, m, start, c.initial_row, c.gains, c.nominal_array)
            if run == "predict_rows_accel":
                CK.predict_rows_accel(*args, CK.new_scratch(), off, tau, act)
            elif run == "parallel":
                CK.predict_rows_parallel(*args, off, tau, act, 2)
            else:
                _per_row(*args, CK.new_scratch(), off, tau, act)
            outs.append((m, tau, act))
        for m, tau, act in outs[:2]:
            for x, y in zip((m, tau, act), outs[2], strict=True):
                assert np.array_equal(x, y, equal_nan=True), (name, k)
        mem = outs[0][0]
        obs, *_ = venv.step(outs[0][2])


@pytest.mark.parametrize("name", ["anfitsm", "hsia", "smc", "ctc", "ismc", "pidctc", "pid"])
def test_single_observation_path_equals_the_batched_path(name) -> None:
    """predict of one (25,) observation (the array-table path) against predict of the same
    observation as a (1, 25) batch: the same actions and memories, bit for bit, through
    fresh starts (state None), restarts in every form episode_start takes, and a
    non-contiguous observation; the caller's state is never written."""
    single, batch = make_controller(name), make_controller(name)
    venv = SchonfliesFTCVectorEnv(1, scenario="random", trajectory=SHORT)
    obs, _ = venv.reset(seed=5)
    s1 = s2 = None
    starts = {7: [True], 13: (True,), 19: np.array([True]), 23: [np.True_], 29: [1]}
    wide = np.zeros((2, 25))
    last = None
    for k in range(36):
        o = obs[0]
        if k == 31:  # a strided row: the path copies it into its buffer
            wide[:, :] = o
            o = wide.T.copy().T[0]
        es = starts.get(k, [False] if k % 2 else None)
        if k == 11:
            s1 = s2 = None
        before = None if s1 is None else s1.copy()
        a1, n1 = single.predict(o, s1, es)
        a2, n2 = batch.predict(o[None, :], s2, None if es is None else np.asarray(es, bool))
        assert a1.shape == (4,) and n1.shape == n2.shape
        assert np.array_equal(a1, a2[0]) and np.array_equal(n1, n2), (name, k)
        if before is not None:
            assert np.array_equal(s1, before)  # the caller's state is not written
        assert n1 is not s1 and not np.shares_memory(a1, n1)
        if last is not None:  # what the last call returned is the caller's: not written
            assert np.array_equal(last[0], last[1]) and np.array_equal(last[2], last[3])
        last = (a1, a1.copy(), n1, n1.copy())
        s1, s2 = n1, n2
        obs, *_ = venv.step(a1[None, :])
