"""The engine's two ways to run a batch of suite episodes of one path.

* :func:`run_compiled`: compiled laws in the suite runner's compiled closed loop
  (:func:`baselines.engine.runner.run_suite`, no Python per control period; the fast path).
* :func:`run_vector`: any other policy on the native vector environment
  (:class:`~schonflies_env.envs.vector_env.SchonfliesFTCVectorEnv`), one ``predict`` per
  agent step for the whole batch: the one Python episode loop of the project's scores.

Both produce the same :class:`~baselines.engine.records.EpisodeRecord` from the same
quantities: ITAE* is ``-return / reward_scale`` of the episode kernel's rewards, the joint
criteria the kernel's Eq. 45 sums, the task criteria the right-endpoint sums of
:func:`schonflies_env.task.metrics.error_criteria` over the task error, and the effort
measures those of the closed loop (:class:`EffortMeter` is their per-period Python twin:
same definition, same order of additions, so a compiled law wrapped as a Python controller
gives the same record, ``tests/engine/test_engine_paths.py``).
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.engine.closed_loop import LIMIT_FRACTION
from baselines.engine.loss_state import state_at_loss
from baselines.engine.policies import Policy
from baselines.engine.records import EpisodeRecord
from baselines.engine.rules import chatter_budget
from controllers.params import TuningParams
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv
from schonflies_env.robot.params import SimConfig
from schonflies_env.sim.fidelity import resolve_fidelity
from schonflies_env.task import observation as O
from schonflies_env.task.episode import FL_TERM, FL_TRUNC, OUT_PERIODS, EpisodeBatch
from schonflies_env.task.metrics import error_criteria
from schonflies_env.task.trajectory import TrajectoryConfig

COMPILED_BATCH = 128
"""chosen: episodes per call of the compiled loop when task-space criteria are logged
(the task-error log of 128 episodes is 72 MB)."""


def tags(ep: Any) -> dict[str, Any]:
    """The record fields that come from the suite episode (SuiteEpisode)."""
    sc = ep.scenario
    return {"scenario": ep.id, "split": ep.split, "track": ep.track, "family": ep.family,
            "kind": ep.kind, "level": ep.level, "path": ep.path, "seed": ep.seed,
            "actuators": tuple(sorted({int(f.actuator) + 1 for f in sc.faults}))}


def _budget(ep: Any) -> float:
    return chatter_budget(ep.scenario, TuningParams())


class EffortMeter:
    """Per control period of an :class:`EpisodeBatch`, the closed loop's effort measures
    (:func:`baselines.engine.closed_loop.loop_chunk`): for every period an episode was stepped and
    not lost in, the total variation of the saturated command from its second period on,
    the count of samples at the limit, and the task-error sums of Eq. 45.  Episodes stop
    being measured when they end (``active``)."""

    def __init__(self, batch: EpisodeBatch, task: bool = True) -> None:
        n = batch.n
        self.tv = np.zeros((n, 4))
        self.nlim = np.zeros((n, 4), dtype=np.int64)
        self.prev = np.zeros((n, 4))
        self.k = np.zeros(n, dtype=np.int64)
        self.lost_k = np.full(n, -1, dtype=np.int64)
        self.active = np.ones(n, dtype=bool)
        self.lim = batch.sim.tau_max * LIMIT_FRACTION
        self.L = batch.sim.sample_time
        self.task = task
        self.task_sums = np.zeros((n, 3))
        self.last_true = batch.plant.true.copy()  # the last sample before a loss

    def __call__(self, batch: EpisodeBatch, periods: int) -> None:
        if periods != 1:
            raise RuntimeError("EffortMeter measures one control period per step")
        if self._all_running(batch):
            return
        stepped = self.active & (batch.out[:, OUT_PERIODS] != 0.0)
        if not stepped.any():
            return
        self.k[stepped] += 1
        term = stepped & (batch.flags[:, FL_TERM] != 0)
        self.lost_k[term] = self.k[term]
        ok = stepped & ~term
        u = batch.plant.torque[:, :4]
        second = ok & (self.k >= 2)
        self.tv[second] += np.abs(u[second] - self.prev[second])
        self.prev[ok] = u[ok]
        self.nlim[ok] += np.abs(u[ok]) >= self.lim
        self.last_true[ok] = batch.plant.true[ok]
        if self.task:
            e = np.where(ok[:, None], batch.task_error, 0.0)
            t = self.k * self.L
            ae = np.abs(e).sum(axis=1)
            se = (e * e).sum(axis=1)
            # Same terms as error_criteria's right-endpoint sums, added period by period.
            self.task_sums[ok, 0] += (t * ae)[ok]
            self.task_sums[ok, 1] += (t * se)[ok]
            self.task_sums[ok, 2] += se[ok]
        self.active &= ~(term | (stepped & (batch.flags[:, FL_TRUNC] != 0)))


    def _all_running(self, batch: EpisodeBatch) -> bool:
        """The common period: every episode measured, stepped and still running (the same
        additions as the masked path below, without its fancy indexing)."""
        if not self.active.all() or (batch.out[:, OUT_PERIODS] == 0.0).any() or \
                batch.flags[:, FL_TERM:FL_TRUNC + 1].any():
            return False
        self.k += 1
        u = batch.plant.torque[:, :4]
        if self.k[0] >= 2 and (self.k >= 2).all():
            self.tv += np.abs(u - self.prev)
        elif (self.k >= 2).any():
            return self._undo()
        self.prev[...] = u
        self.nlim += np.abs(u) >= self.lim
        self.last_true[...] = batch.plant.true
        if self.task:
            e = batch.task_error
            t = self.k * self.L
            se = (e * e).sum(axis=1)
            self.task_sums[:, 0] += t * np.abs(e).sum(axis=1)
            self.task_sums[:, 1] += t * se
            self.task_sums[:, 2] += se
        return True

    def _undo(self) -> bool:
        self.k -= 1
        return False


def _at_loss(true_rows: np.ndarray, lost: np.ndarray) -> list[dict[str, float | None] | None]:
    """``at_loss`` of each episode from its true state log (K+1, N, 8), NaN after a loss
    (a lost episode's last finite sample is its state before the loss)."""
    out: list[dict[str, float | None] | None] = [None] * true_rows.shape[1]
    idx = np.flatnonzero(lost)
    if not idx.size:
        return out
    ke, speed = state_at_loss(true_rows[:, idx])
    for j, i in enumerate(idx):
        out[i] = {"kinetic_energy": None if math.isnan(ke[j]) else float(ke[j]),
                  "peak_speed": None if math.isnan(speed[j]) else float(speed[j])}
    return out


def _effort(tv: np.ndarray, nlim: np.ndarray, steps: np.ndarray, L: float,
            duration: float) -> tuple[np.ndarray, ...]:
    """(chatter, saturation share) per episode: the closed loop's mean |Δτ| of the worst
    actuator over k >= 2 (:func:`baselines.engine.runner.effort`), and the largest time an
    actuator spent at the limit over the episode's duration (the reference's)."""
    chatter = tv.max(axis=1) / np.maximum(steps - 1, 1)
    share = nlim.max(axis=1) * L / duration
    return chatter, share


def _task_from_log(t: np.ndarray, log: np.ndarray) -> np.ndarray:
    """(N, 3) task-space ITAE, ITASE, IASE from a (K+1, N, 4) task-error log (NaN after a
    loss), each the total over x, y, z and ψ."""
    c = error_criteria(t, log)
    return np.stack([c["ITAE"].sum(axis=-1), c["ITASE"].sum(axis=-1),
                     c["IASE"].sum(axis=-1)], axis=1)


def fidelity_name(fidelity: Any, ep: Any) -> str:
    """The record's ``fidelity``: the run's level (or custom name), else the scenario's."""
    return (resolve_fidelity(fidelity) if fidelity is not None else ep.scenario.fidelity).name


def run_compiled(policies: Sequence[Policy], episodes: Sequence[Any],
                 trajectory: TrajectoryConfig, task: bool = True,
                 fidelity: Any = None) -> list[EpisodeRecord]:
    """Compiled laws on episodes of one path, in the compiled closed loop (``fidelity``:
    the plant's drive train for every episode, None: each scenario's own)."""
    from baselines.engine.runner import run_suite

    budgets = [_budget(e) for e in episodes]
    L = SimConfig().sample_time
    out: list[EpisodeRecord] = []
    step = COMPILED_BATCH if task else len(episodes)
    for p in policies:
        for lo in range(0, len(episodes), step):
            eps = episodes[lo:lo + step]
            t0 = time.perf_counter()
            unrec = any(e.track == "unrecoverable" for e in eps)
            logs = (("task_error",) if task else ()) + (("true",) if unrec else ())
            res = run_suite({p.name: p.obj}, [e.scenario for e in eps], trajectory=trajectory,
                            progress=False, logs=logs, fidelity=fidelity)
            wall = (time.perf_counter() - t0) / len(eps)
            lt = res.loss_time[0]
            crit_task = np.full((len(eps), 3), math.nan)
            if task:
                log = res.logs["task_error"][p.name]
                crit_task = _task_from_log(np.arange(log.shape[0]) * L, log)
            loss = (_at_loss(res.logs["true"][p.name], ~np.isnan(lt)) if unrec
                    else [None] * len(eps))
            for j, e in enumerate(eps):
                lost = not math.isnan(lt[j])
                out.append(EpisodeRecord(
                    policy=p.name, itae_star=float(res.itae_star[0, j]), lost=lost,
                    lost_at=float(lt[j]) if lost else None, itae=float(res.itae[0, j]),
                    itase=float(res.itase[0, j]), iase=float(res.iase[0, j]),
                    itae_task=float(crit_task[j, 0]), itase_task=float(crit_task[j, 1]),
                    iase_task=float(crit_task[j, 2]), policy_spec=p.spec, policy_kind=p.kind,
                    chatter=float(res.mean_dtau[0, j]), chatter_budget=budgets[lo + j],
                    saturation_share=float(res.time_at_limit[0, j] / trajectory.duration),
                    wall_time=wall, at_loss=loss[j], fidelity=fidelity_name(fidelity, e),
                    **tags(e)))
    return out


def _failed(p: Policy, e: Any, reason: str) -> EpisodeRecord:
    return EpisodeRecord(policy=p.name, itae_star=math.nan, failed=True, failure=reason,
                         policy_spec=p.spec, policy_kind=p.kind, **tags(e))


def _check_action(a: Any, n: int) -> tuple[np.ndarray | None, np.ndarray, str]:
    """(the (n, 4) action or None, rows that are bad, why)."""
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as err:
        return None, np.ones(n, dtype=bool), f"action is not numeric ({err})"
    if arr.shape != (n, 4):
        return None, np.ones(n, dtype=bool), (f"predict returned an action of shape "
                                              f"{arr.shape}, expected ({n}, 4)")
    bad = ~np.isfinite(arr).all(axis=1)
    return arr, bad, "predict returned a non-finite action"


class TraceMeter:
    """Per control period, the signals an episode page draws: measured Θ − Θ_d, the
    saturated command and the task error of the batch's episodes ``rows`` (default all;
    lists of (len(rows), 4) copies)."""

    def __init__(self, batch: EpisodeBatch, rows: Sequence[int] | None = None) -> None:
        self.rows = (np.arange(batch.n) if rows is None
                     else np.asarray(rows, dtype=np.intp).reshape(-1))
        self.joint_error: list[np.ndarray] = []
        self.torque = [np.zeros((len(self.rows), 4))]
        self.task_error: list[np.ndarray] = []
        self._log_errors(batch)

    def _log_errors(self, batch: EpisodeBatch) -> None:
        obs = batch.obs[self.rows]
        self.joint_error.append(obs[:, O.THETA] - obs[:, O.THETA_D])
        self.task_error.append(batch.task_error[self.rows])

    def __call__(self, batch: EpisodeBatch, periods: int) -> None:
        self._log_errors(batch)
        self.torque.append(batch.plant.torque[self.rows, :4])


def _one_torch_thread() -> int | None:
    """Torch inference on one thread while an episode loop runs (the previous count, or
    None without torch): a float32 policy's actions depend on how many threads split its
    matrix products, so one thread everywhere makes the same episode bit for bit the same
    in-process, on a process pool, on Ray workers and on the report's re-simulation (and is
    what training uses: ``train.py --threads 1``)."""
    th = sys.modules.get("torch")
    if th is None:
        return None
    old = int(th.get_num_threads())
    if old != 1:
        th.set_num_threads(1)
    return old


def _restore_torch_threads(old: int | None) -> None:
    th = sys.modules.get("torch")
    if old is not None and th is not None and old != 1:
        th.set_num_threads(old)


@dataclass(frozen=True)
class AgentStep:
    """One agent step of :func:`run_vector`'s batch as the vector environment returned it
    (its own arrays: a hook keeps copies of what it changes).  A row that ended in this
    step has restarted already (same-step autoreset): its last observation is
    ``info["final_obs"][i]`` and its last step's info ``info["final_info"]``; rows that
    had ended before were stepped with a zero action and are not ``live``."""

    action: np.ndarray
    """(N, 4) the actions stepped."""
    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: dict[str, Any]
    live: np.ndarray
    """(N,) the rows whose episode was running before this step (the ones it belongs to)."""


StepHook = Callable[[AgentStep], None]


def run_vector(policy: Policy, episodes: Sequence[Any], trajectory: TrajectoryConfig,
               task: bool = True, fidelity: Any = None,
               meters: Sequence[Any] = (), on_env: Any = None,
               on_step: Sequence[StepHook] = ()) -> list[EpisodeRecord]:
    """One episode of ``policy`` per suite episode, all in one native vector environment,
    deterministic; an episode whose action is non-finite or mis-shaped, or whose
    ``predict`` raised, is recorded as failed with the reason (the rest go on).

    :param meters: factories ``make(batch) -> meter`` of more ``meter(batch, periods)``
        callables to run after every period (e.g. :class:`TraceMeter`), built after the
        reset (a meter sees an ending episode's state before its row restarts).
    :param on_env: called with the vector environment after its reset (a caller that needs
        the environment's resolved arguments: residual scale, injection).
    :param on_step: callables run with every agent step's :class:`AgentStep` (a caller
        that keeps what the environment returns: rewards, final observations, infos)."""
    n = len(episodes)
    venv = SchonfliesFTCVectorEnv(n, scenario=[e.scenario for e in episodes],
                                  trajectory=trajectory, fidelity=fidelity, **policy.env_kwargs)
    t0 = time.perf_counter()
    obs, _ = venv.reset(seed=[int(e.seed) for e in episodes])
    if on_env is not None:
        on_env(venv)
    batch = venv.core.batch
    meter = EffortMeter(batch, task)
    extra = [make(batch) for make in meters]
    batch.meters.extend([meter, *extra])
    ret = np.zeros(n)
    done = np.zeros(n, dtype=bool)
    failure: list[str | None] = [None] * n
    crit = np.zeros((n, 3))
    state: Any = None
    start = np.ones(n, dtype=bool)
    threads = _one_torch_thread()
    try:
        while not done.all():
            try:
                action, state = policy.obj.predict(obs, state=state, episode_start=start,
                                                   deterministic=True)
            except Exception as err:  # noqa: BLE001 - recorded, the run goes on
                msg = f"predict raised {type(err).__name__}: {err}"
                tb = traceback.format_exc(limit=2).strip().splitlines()[-1]
                for i in np.flatnonzero(~done):
                    failure[i] = f"{msg} ({tb})" if tb not in msg else msg
                break
            start = np.zeros(n, dtype=bool)
            a, bad, why = _check_action(action, n)
            bad &= ~done
            for i in np.flatnonzero(bad):
                failure[i] = why
            done |= bad
            if a is None or done.all():
                break
            a = np.where(done[:, None], 0.0, a)
            obs, r, term, trunc, info = venv.step(a)
            live = ~done
            for hook in on_step:
                hook(AgentStep(a, obs, r, term, trunc, info, live))
            ret[live] += r[live]
            ended = live & (term | trunc)
            if ended.any():
                fi = info["final_info"]
                for i in np.flatnonzero(ended):
                    crit[i] = (fi["ITAE"][i], fi["ITASE"][i], fi["IASE"][i])
                meter.active[ended] = False
            done |= ended
    finally:
        _restore_torch_threads(threads)
        for m in (meter, *extra):
            batch.meters.remove(m)
        venv.close()
    wall = (time.perf_counter() - t0) / n
    return _vector_records(policy, episodes, trajectory, task, fidelity, meter, ret, crit,
                           failure, wall, batch.sim.sample_time)


def _vector_records(policy: Policy, episodes: Sequence[Any], trajectory: TrajectoryConfig,
                    task: bool, fidelity: Any, meter: EffortMeter, ret: np.ndarray,
                    crit: np.ndarray, failure: list[str | None], wall: float,
                    L: float) -> list[EpisodeRecord]:
    """The records of :func:`run_vector`'s batch from its meter and sums (L: its sample
    time)."""
    lost = meter.lost_k >= 0
    steps = np.where(lost, meter.lost_k, meter.k)
    chatter, share = _effort(meter.tv, meter.nlim, steps, L, trajectory.duration)
    loss = _at_loss(meter.last_true[None], lost)
    out = []
    for j, e in enumerate(episodes):
        if failure[j] is not None:
            out.append(_failed(policy, e, failure[j]))
            continue
        ts = meter.task_sums[j] * L if task else np.full(3, math.nan)
        out.append(EpisodeRecord(
            policy=policy.name, itae_star=float(-ret[j] / policy.reward_scale), lost=bool(lost[j]),
            lost_at=float(meter.lost_k[j] * L) if lost[j] else None, itae=float(crit[j, 0]),
            itase=float(crit[j, 1]), iase=float(crit[j, 2]), itae_task=float(ts[0]),
            itase_task=float(ts[1]), iase_task=float(ts[2]), policy_spec=policy.spec,
            policy_kind=policy.kind, chatter=float(chatter[j]), chatter_budget=_budget(e),
            saturation_share=float(share[j]), wall_time=wall, at_loss=loss[j],
            fidelity=fidelity_name(fidelity, e), **tags(e)))
    return out


def trace_vector(policy: Policy, episodes: Sequence[Any], trajectory: TrajectoryConfig,
                 rows: Sequence[int] = (0,), fidelity: Any = None
                 ) -> list[tuple[EpisodeRecord, dict[str, np.ndarray]]]:
    """A batch of episodes of one path run by :func:`run_vector` as the engine runs it
    (``episodes`` in one vector environment, in this order: a policy whose arithmetic
    depends on the batch, such as a torch network's float32 inference, gives its records
    only in their own batch, :func:`baselines.engine.evaluate.chunks`), with the signals of
    the episodes ``rows`` logged: for each of them (its record, {"t", "joint_error",
    "torque", "task_error"} as (K+1, 4) arrays, NaN after the episode ended).  One
    episode: ``trace_vector(policy, [episode], trajectory)[0]``."""
    rows = [int(i) for i in rows]
    if not rows or not all(0 <= i < len(episodes) for i in rows):
        raise ValueError(f"rows {rows} must name episodes of the batch of {len(episodes)}")
    tm: list[TraceMeter] = []

    def make(batch: EpisodeBatch) -> TraceMeter:
        tm.append(TraceMeter(batch, rows))
        return tm[-1]

    recs = run_vector(policy, episodes, trajectory, task=False, fidelity=fidelity,
                      meters=[make])
    L = SimConfig().sample_time
    k1 = int(round(trajectory.duration / L)) + 1
    logs = {name: np.stack(getattr(tm[0], name)) for name in
            ("joint_error", "torque", "task_error")}  # (periods + 1, len(rows), 4)
    out = []
    for j, i in enumerate(rows):
        rec = recs[i]
        end = int(round(rec.lost_at / L)) if rec.lost else k1  # NaN from the loss on
        trace = {"t": np.arange(k1) * L}
        for name, got in logs.items():
            a = np.full((k1, 4), np.nan)
            n = min(len(got), end, k1)
            a[:n] = got[:n, j]
            trace[name] = a
        out.append((rec, trace))
    return out


__all__ = ["AgentStep", "EffortMeter", "StepHook", "TraceMeter", "run_compiled", "run_vector",
           "tags", "trace_vector"]
