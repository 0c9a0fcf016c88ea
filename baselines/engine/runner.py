"""Closed-loop suites in one compiled loop: controller + plant + metrics, no Python per period.

    from baselines.engine.runner import run_suite
    res = run_suite({n: make_controller(n) for n in names()}, scenarios)
    res.itae["anfitsm"]          # (S,) ITAE of Eq. 45 per scenario
    res.records()                # one dict per episode (ITAE, ITASE, IASE, loss time, effort)

Per control period of every episode the loop evaluates the episode's compiled law
(:func:`controllers.kernels.law_row`: ANFITSM-TDE Eqs. 29, 33-35, Hsia, Jin, SMC, CTC) on
its observation, then steps the plant, the Eq. 45 sums and the termination rule with the
environment's own compiled step (:func:`schonflies_env.task.episode.episode_step_ws`,
which runs ``_pre``/``_block``/``_post``; inlined into the loop, so the loop runs the very
source ``env.step`` runs, on the same scratch layout), and optionally the TDE residual of Eq. 42
(:func:`controllers.kernels.residual_row`).  From :data:`PARALLEL_MIN` episodes per
thread the batch is cut into contiguous chunks, one per thread, each run by
:func:`loop_chunk`, which releases the GIL (``nogil``).  Threads, not a numba ``prange``
wrapper: the wrapper cost 10-11 s of compilation on a cold cache (measured) for the same
one-chunk-per-thread schedule.  Python only runs between batches of episodes and, for noisy
scenarios, every ``NOISE_BLOCK`` periods to refill the noise streams (the plant's own
refill, the same draws).

The results equal a ``predict`` + ``env.step`` loop on ``gym.make("SchonfliesFTC-v0")``
(tests/baselines/test_runner.py) and :func:`baselines.rollout.rollout` uses this loop for compiled
controllers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np
from tqdm import tqdm

from baselines.engine import closed_loop
from baselines.engine.closed_loop import loop_chunk
from controllers import kernels as CK
from controllers.base import CompiledController, Controller
from controllers.fdi import TDEResidual
from schonflies_env.robot.compile_notice import notice, refresh
from schonflies_env.robot.params import ERROR_BOUND, RobotParams, SimConfig
from schonflies_env.sim.fidelity import FidelitySpec
from schonflies_env.sim.plant import NOISE_BLOCK
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import episode
from schonflies_env.task.episode import (
    OUT_IASE,
    OUT_ITAE,
    RC_NONFINITE,
    RC_OK,
    EpisodeBatch,
)
from schonflies_env.task.metrics import sample_time
from schonflies_env.task.trajectory import TrajectoryConfig

LOGS = ("obs", "true", "torque", "delivered", "task_error", "ctrl_state", "residual")
"""Per-period logs :func:`run_rows` can keep (``residual`` needs a residual generator)."""


LOOP_COMPILE_S = 22.0
"""Measured: the closed loop with the laws and the inlined episode step, on a cold cache
(21.6 s on the 2-core reference machine, idle)."""
LOOP_SOURCES = tuple(dict.fromkeys((Path(closed_loop.__file__), *episode.SOURCES,
                                    *CK.SOURCES)))
"""Files whose code the cached closed loop holds (its cache is dropped when one changes)."""
_REFRESHED: list[bool] = []
PARALLEL_MIN = 16
"""Episodes per thread from which a batch runs threaded (below: one thread)."""
_ROWS = frozenset(range(15)) | {17, 18, 19, 20, 23, 25, 26, 27, 28, 29}
"""Positions of loop_chunk's per-episode arguments (sliced per chunk; the others shared)."""


def _chunks(args: tuple, n: int, chunks: int) -> list[tuple[tuple, int]]:
    """(loop_chunk arguments of episodes lo .. hi-1 (views), lo) for each chunk."""
    out = []
    for c in range(chunks):
        lo, hi = c * n // chunks, (c + 1) * n // chunks
        out.append((tuple(a[lo:hi] if i in _ROWS else a for i, a in enumerate(args)), lo))
    return out


def law_arrays(ctrls: Sequence[CompiledController]) -> tuple[np.ndarray, ...]:
    """(KIND (N,), GAINS (N, N_GAINS), PNOM (N, P), MEM (N, MAX_STATE)) of one controller
    per episode, the memory fresh."""
    n = len(ctrls)
    kind = np.array([c.law_kind for c in ctrls], dtype=np.int64)
    gains = np.ascontiguousarray(np.stack([c.gains for c in ctrls]))
    pnom = np.ascontiguousarray(np.stack([c.nominal_array for c in ctrls]))
    mem = np.zeros((n, CK.MAX_STATE))
    for i, c in enumerate(ctrls):
        mem[i, :c.state_dim] = c.initial_row
    return kind, gains, pnom, mem


def compiled(ctrl: Controller) -> bool:
    """Whether ``ctrl`` runs in the compiled loop (one of the laws of controllers.kernels)."""
    return isinstance(ctrl, CompiledController) and ctrl.is_compiled_law


@dataclass
class RowsResult:
    """Raw outputs of :func:`run_rows` for N episodes on the grid t_k = k L, k = 0..K."""

    t: np.ndarray  # (K+1,)
    reference: dict
    criteria: np.ndarray  # (N, 3) ITAE, ITASE, IASE (Eq. 45), to the loss if lost
    lost_step: np.ndarray  # (N,) step at which the episode was lost, -1 if never
    itae_star: np.ndarray  # (N,) -return: ITAE with the environment's termination charge
    status: np.ndarray  # (N,) plant status at the loss (or 0)
    tv: np.ndarray  # (N, 4) total variation of the saturated command (k >= 1, to the loss)
    at_limit: np.ndarray  # (N, 4) samples at the torque limit
    logs: dict[str, np.ndarray] = field(default_factory=dict)  # (K+1, N, ·), NaN after a loss
    sim: SimConfig = field(default_factory=SimConfig)


def _threads() -> int:
    return numba.get_num_threads()


def _log_buffers(batch: EpisodeBatch, logs: Sequence[str]) -> tuple[np.ndarray, ...]:
    """(obs, true, torque, delivered, task_error, ctrl_state, residual raw, residual
    filtered) logs of a batch, (K+1, N, ·), first dimension 0 where not asked for; sample 0
    filled."""
    n, kend = batch.n, batch.k_end

    def buf(name: str, dim: int) -> np.ndarray:
        # Not pre-filled: the loop writes every period an episode runs; _nan_tails marks
        # the rest (a NaN pre-fill of the paper job's 0.3 GB of logs took 0.5-2.5 s).
        return np.empty((kend + 1 if name in logs else 0, n, dim))

    lobs, ltrue = buf("obs", batch.obs.shape[1]), buf("true", 8)
    ltor, ldel, ltask = buf("torque", 4), buf("delivered", 4), buf("task_error", 4)
    lmem = buf("ctrl_state", CK.MAX_STATE)
    lraw, lrf = buf("residual", 4), buf("residual", 4)
    if lobs.shape[0]:
        lobs[0] = batch.obs
    if ltrue.shape[0]:
        ltrue[0] = batch.plant.true
    for a in (ltor, ldel, ltask):
        if a.shape[0]:
            a[0] = 0.0  # no command before t = 0; the episode starts on the reference
    return lobs, ltrue, ltor, ldel, ltask, lmem, lraw, lrf


def _drive(batch: EpisodeBatch, args: tuple, threads: int) -> None:
    """Run :func:`loop_chunk` over the batch to its end: one chunk per thread from
    :data:`PARALLEL_MIN` episodes per thread, the noise streams refilled between calls."""
    n, kend, p = batch.n, batch.k_end, batch.plant
    chunks = max(1, min(threads, n // PARALLEL_MIN))
    parts = _chunks(args, n, chunks)
    pool = ThreadPoolExecutor(chunks - 1) if chunks > 1 else None
    done = 0
    try:
        while done < kend and not batch.ended.all():
            # Noise: every stream gets a full block of unread samples (the plant's own
            # refill: the same draws as the environment's block-by-block stream).
            if p.noisy.any():
                p.refill_noise(NOISE_BLOCK)
                seg = min(NOISE_BLOCK, kend - done)
            else:
                seg = kend - done
            if pool is not None:  # loop_chunk releases the GIL: one chunk per thread
                futs = [pool.submit(loop_chunk, *a, lo, seg) for a, lo in parts[1:]]
                rc = max([loop_chunk(*parts[0][0], 0, seg)] + [f.result() for f in futs])
            else:
                rc = loop_chunk(*args, 0, seg)
            if rc == RC_NONFINITE:
                raise ValueError("a controller commanded a non-finite torque")
            if rc != RC_OK:
                raise RuntimeError(f"compiled closed loop failed: code {rc}")  # pragma: no cover
            done += seg
    finally:
        if pool is not None:
            pool.shutdown()


def run_rows(
    ctrls: Sequence[Controller],
    scenarios: Sequence[Scenario],
    seeds: Sequence[int | None] | None = None,
    nominal: RobotParams | None = None,
    sim: SimConfig | None = None,
    trajectory: TrajectoryConfig | None = None,
    error_bound: float = ERROR_BOUND,
    residual: TDEResidual | None = None,
    logs: Sequence[str] = (),
    n_threads: int | None = None,
    fidelity: FidelitySpec = None,
) -> RowsResult:
    """One batch: episode i runs ``ctrls[i]`` on ``scenarios[i]`` (noise seed ``seeds[i]``)
    to the end of the reference or its loss, in the compiled loop.

    :param logs: names in :data:`LOGS` to keep per period (``ctrl_state``: the memory after
        the law at t_k, MAX_STATE columns; ``residual``: raw and filtered, as
        ``residual_raw``/``residual``).
    :param fidelity: the drive train of every episode's plant (a level name, a dict or a
        ``Fidelity``, docs/fidelity.md), replacing the scenarios' own; None: each scenario's
        own (per episode: ``dataclasses.replace(scenario, fidelity=...)``).
    :raises TypeError: a controller that is not one of the compiled laws.
    """
    if len(ctrls) != len(scenarios) or not ctrls:
        raise ValueError("one controller per scenario, at least one")
    for c in ctrls:
        if not compiled(c):
            raise TypeError(f"{type(c).__name__} is not a compiled law (controllers.kernels); "
                            "run it with baselines.rollout.rollout")
    bad = set(logs) - set(LOGS)
    if bad or ("residual" in logs and residual is None):
        raise ValueError(f"logs must name some of {LOGS} (residual needs a residual "
                         f"generator), got {tuple(logs)}")
    if not _REFRESHED:
        _REFRESHED.append(refresh(loop_chunk, LOOP_SOURCES))
    notice("closed-loop", [loop_chunk], LOOP_COMPILE_S)
    batch = EpisodeBatch(list(scenarios), nominal, sim, trajectory, error_bound, parallel=False,
                         fidelity=fidelity)
    batch.reset(seeds=None if seeds is None else list(seeds))
    n = batch.n
    kind, gains, pnom, mem = law_arrays(ctrls)

    lobs, ltrue, ltor, ldel, ltask, lmem, lraw, lrf = _log_buffers(batch, logs)
    if residual is not None:
        rmem = residual.initial_state(n)
        raw0, f0 = residual.update(batch.obs, rmem)
        if lraw.shape[0]:
            lraw[0], lrf[0] = raw0, f0
        rg, rp = residual.gains, residual.nominal_array
    else:
        rmem, rg, rp = np.zeros((n, CK.FDI_STATE)), np.zeros(CK.N_GAINS), pnom[0].copy()
    tprev, tv, nlim = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4), dtype=np.int64)
    lostk = np.full(n, -1, dtype=np.int64)
    ret = np.zeros(n)
    threads = _threads() if n_threads is None else n_threads
    args = (*batch.kernel_args, kind, gains, pnom, mem, rg, rp, rmem, residual is not None,
            tprev, tv, nlim, lostk, ret, lobs, ltrue, ltor, ldel, ltask, lmem, lraw, lrf)
    _drive(batch, args, threads)
    _nan_tails(lostk, (lobs, ltrue, ltor, ldel, ltask, lraw, lrf), lmem)
    out = {}
    for key, a in (("obs", lobs), ("true", ltrue), ("torque", ltor), ("delivered", ldel),
                   ("task_error", ltask), ("ctrl_state", lmem), ("residual_raw", lraw),
                   ("residual", lrf)):
        if a.shape[0]:
            out[key] = a
    lost = lostk >= 0
    status = np.where(lost, batch.status, 0)
    return RowsResult(t=batch.reference["t"], reference=batch.reference,
                      criteria=batch.out[:, OUT_ITAE:OUT_IASE + 1].copy(), lost_step=lostk,
                      itae_star=-ret / batch.reward_scale,
                      status=status, tv=tv, at_limit=nlim, logs=out, sim=batch.sim)


def _nan_tails(lostk: np.ndarray, logs: Sequence[np.ndarray], lmem: np.ndarray) -> None:
    """NaN where :func:`~baselines.engine.closed_loop.loop_chunk` wrote nothing: from the step at
    which an episode was lost on, and the memory log's last row (the memory is logged
    before each period's step, so it has no entry for the final state)."""
    for j in np.flatnonzero(lostk >= 0):
        for a in logs:
            if a.shape[0]:
                a[lostk[j]:, j] = np.nan
        if lmem.shape[0]:
            lmem[lostk[j]:, j] = np.nan
    if lmem.shape[0]:
        lmem[-1] = np.nan


@dataclass
class SuiteResult:
    """Per-episode results of :func:`run_suite`, each (C, S) in the order of the inputs.

    ``loss_time`` is NaN where the episode was not lost (``records()`` gives None there).
    ``itae_star`` = -return: the ITAE with the environment's termination charge (a lost
    episode charged at the error bound to the end, :mod:`schonflies_env.task.episode`).
    ``mean_dtau`` = max_i Σ_k |τ_i,k - τ_i,k-1| / (steps - 1) and ``time_at_limit`` =
    max_i (time with |τ_i| at τ_max) are the tuning procedure's effort measures.
    """

    controllers: list[str]
    scenarios: list[Scenario]
    itae: np.ndarray
    itase: np.ndarray
    iase: np.ndarray
    loss_time: np.ndarray
    itae_star: np.ndarray
    status: np.ndarray
    mean_dtau: np.ndarray
    time_at_limit: np.ndarray
    wall_time: float = 0.0
    logs: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def records(self) -> list[dict]:
        """One dict per (controller, scenario)."""
        out = []
        for i, c in enumerate(self.controllers):
            for j, sc in enumerate(self.scenarios):
                lt = self.loss_time[i, j]
                out.append({
                    "controller": c, "scenario": sc.name, "ITAE": float(self.itae[i, j]),
                    "ITASE": float(self.itase[i, j]), "IASE": float(self.iase[i, j]),
                    "lost_at": None if math.isnan(lt) else float(lt),
                    "status": int(self.status[i, j]),
                    "mean_dtau": float(self.mean_dtau[i, j]),
                    "time_at_limit": float(self.time_at_limit[i, j])})
        return out


def effort(res: RowsResult) -> tuple[np.ndarray, np.ndarray]:
    """(mean |Δτ|, time at the limit) per episode, as the tuning procedure defines them."""
    L = sample_time(res.t)
    kend = len(res.t) - 1
    steps = np.where(res.lost_step >= 0, res.lost_step, kend)
    mean_dtau = res.tv.max(axis=1) / np.maximum(steps - 1, 1)
    return mean_dtau, res.at_limit.max(axis=1) * L


def run_suite(
    controllers: Mapping[str, Controller],
    scenarios: Sequence[Scenario],
    nominal: RobotParams | None = None,
    sim: SimConfig | None = None,
    trajectory: TrajectoryConfig | None = None,
    error_bound: float = ERROR_BOUND,
    progress: bool | str = True,
    residual: TDEResidual | None = None,
    logs: Sequence[str] = (),
    seeds: Sequence[int | None] | None = None,
    batch_size: int | None = None,
    fidelity: FidelitySpec = None,
) -> SuiteResult:
    """Every controller on every scenario, one full episode each, in the compiled loop.

    :param controllers: name -> a compiled controller (the registered ones, or any built by
        ``make_controller``); a Python-only controller raises TypeError.
    :param scenarios: S scenarios (noise seed: ``seeds[j]``, else the scenario's own, else 0).
    :param error_bound: |e|_inf [rad] at which an episode is lost (the environment's rule).
    :param progress: a tqdm bar over the batches (a string is its description).
    :param residual: also run this FDI residual generator (Eq. 42) on every episode.
    :param logs: per-period logs to keep (:data:`LOGS`), in ``SuiteResult.logs[name]``.
    :param batch_size: episodes per batch (default: 128 per thread).
    :param fidelity: the drive train of every plant (:func:`run_rows`); None: each
        scenario's own.
    """
    t0 = time.perf_counter()
    names = list(controllers)
    scs = list(scenarios)
    if not names or not scs:
        raise ValueError("run_suite needs at least one controller and one scenario")
    if seeds is not None and len(seeds) != len(scs):
        raise ValueError("one seed per scenario")
    rows = [(c, j) for c in names for j in range(len(scs))]
    size = batch_size or 128 * _threads()
    ns, ncs = len(scs), len(names)
    shape = (ncs, ns)
    crit = np.zeros((ncs * ns, 3))
    star = np.zeros(ncs * ns)
    lost = np.full(ncs * ns, -1, dtype=np.int64)
    status = np.zeros(ncs * ns, dtype=np.int64)
    mdt, tal = np.zeros(ncs * ns), np.zeros(ncs * ns)
    parts: dict[str, list[np.ndarray]] = {}
    L = (sim or SimConfig()).sample_time
    starts = range(0, len(rows), size)
    bar = tqdm(total=len(rows), desc=progress if isinstance(progress, str) else "suite",
               unit="episode", disable=not progress, leave=False)
    for lo in starts:
        part = rows[lo:lo + size]
        res = run_rows([controllers[c] for c, _ in part], [scs[j] for _, j in part],
                       None if seeds is None else [seeds[j] for _, j in part], nominal, sim,
                       trajectory, error_bound, residual, logs, fidelity=fidelity)
        sl = slice(lo, lo + len(part))
        crit[sl], lost[sl], status[sl] = res.criteria, res.lost_step, res.status
        star[sl] = res.itae_star
        mdt[sl], tal[sl] = effort(res)
        for k, a in res.logs.items():
            parts.setdefault(k, []).append(a)
        bar.update(len(part))
    bar.close()
    loss_time = np.where(lost >= 0, lost * L, np.nan)
    out_logs: dict[str, dict[str, np.ndarray]] = {}
    for k, a in parts.items():
        full = np.concatenate(a, axis=1)
        out_logs[k] = {c: full[:, i * ns:(i + 1) * ns] for i, c in enumerate(names)}
    return SuiteResult(
        controllers=names, scenarios=scs, itae=crit[:, 0].reshape(shape),
        itase=crit[:, 1].reshape(shape), iase=crit[:, 2].reshape(shape),
        loss_time=loss_time.reshape(shape), itae_star=star.reshape(shape),
        status=status.reshape(shape),
        mean_dtau=mdt.reshape(shape), time_at_limit=tal.reshape(shape),
        wall_time=time.perf_counter() - t0, logs=out_logs)


__all__ = ["LOGS", "RowsResult", "SuiteResult", "compiled", "loop_chunk", "run_rows",
           "run_suite"]
