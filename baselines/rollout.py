"""Closed-loop runs of analytic controllers through
:class:`schonflies_env.task.episode.EpisodeBatch`.

One batch holds every (controller, scenario, seed) row of an experiment.  When every
controller is one of the compiled laws (the registered ones), the whole batch runs in the
compiled closed loop of :mod:`baselines.engine.runner` (no Python per control period); otherwise
each controller is called once per step on its own rows (its ``predict`` is vectorised
over them), so a whole comparison costs one compiled plant step plus one ``predict`` per
controller per control period.  The log keeps what the metrics, the fault detector and
the figures need: the observations (what the controllers saw), the true joint state, the
saturated and the delivered torque, and the task-space error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from baselines.engine.runner import compiled, run_rows
from controllers.base import Controller
from controllers.fdi import TDEResidual
from schonflies_env.robot.params import ERROR_BOUND, RobotParams, SimConfig
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O
from schonflies_env.task.episode import EpisodeBatch
from schonflies_env.task.trajectory import TrajectoryConfig


@dataclass(frozen=True)
class Row:
    """One episode of an experiment: which controller, which scenario, which noise seed."""

    controller: str
    scenario: Scenario
    seed: int | None = None
    label: str = ""


@dataclass
class RolloutLog:
    """Everything logged on the sample grid t_k = k L, k = 0..K (index 0: the initial state).

    Arrays are (K+1, N, ·) with N = number of rows; after a row is lost (its pose became
    unreachable/singular, or its error left ``error_bound``) its entries are NaN.
    """

    rows: list[Row]
    t: np.ndarray  # (K+1,)
    obs: np.ndarray  # (K+1, N, 25): what the controllers saw at t_k
    true: np.ndarray  # (K+1, N, 8): true [Θ, Θ̇] at t_k
    torque: np.ndarray  # (K+1, N, 4): saturated command applied over [t_{k-1}, t_k]
    delivered: np.ndarray  # (K+1, N, 4): torque the (faulty) actuators delivered then
    task_error: np.ndarray  # (K+1, N, 4): 𝒳 - 𝒳_d at t_k
    reference: dict  # reference_table of the run
    criteria: np.ndarray  # (N, 3): the environment's ITAE, ITASE, IASE (Eq. 45)
    lost_step: np.ndarray  # (N,): step at which the row was lost, -1 if never
    status: np.ndarray  # (N,): plant status at the loss (or 0)
    ctrl_state: dict[str, np.ndarray] = field(default_factory=dict)  # (K+1, n_rows, dim)
    sim: SimConfig = field(default_factory=SimConfig)
    residual_raw: np.ndarray | None = None  # (K+1, N, 4): Eq. 42 residual, if requested
    residual: np.ndarray | None = None  # (K+1, N, 4): its low-pass filtered version

    def index(self, controller: str, scenario: str | None = None) -> list[int]:
        """Rows of one controller (and scenario name)."""
        return [i for i, r in enumerate(self.rows) if r.controller == controller
                and (scenario is None or r.scenario.name == scenario)]

    @property
    def fault_torque(self) -> np.ndarray:
        """Ground-truth Φ = commanded - delivered (K+1, N, 4)."""
        return self.torque - self.delivered


def rollout(
    controllers: Mapping[str, Controller],
    rows: Sequence[Row],
    nominal: RobotParams | None = None,
    sim: SimConfig | None = None,
    trajectory: TrajectoryConfig | None = None,
    error_bound: float = ERROR_BOUND,
    progress: bool | str = False,
    log_states: bool = True,
    record: tuple[str, ...] = ("obs", "true", "torque", "delivered", "task_error"),
    residual: TDEResidual | None = None,
) -> RolloutLog:
    """Run every row to the end of the reference (or until it is lost).

    :param controllers: name -> controller; each row names one.
    :param rows: the episodes.
    :param error_bound: |e|_inf [rad] at which a row is lost (the environment's rule).
    :param progress: show a tqdm bar (a string is used as its description).
    :param log_states: also log each controller's memory (``ctrl_state``).
    :param record: which arrays to log (the others are left as empty (0, N, ·) arrays):
        large batches (tuning sweeps) keep only what they need.
    :param residual: also run this FDI residual generator online on every row (sample k
        holds the residual computed at t_k, see :meth:`TDEResidual.run`).
    """
    known = {"obs", "true", "torque", "delivered", "task_error"}
    if not set(record) <= known:
        raise ValueError(f"record must name some of {sorted(known)}, got {record}")
    if not rows:
        raise ValueError("rollout needs at least one row")
    for r in rows:
        if r.controller not in controllers:
            raise ValueError(f"row names unknown controller {r.controller!r}")
    if all(compiled(c) for c in controllers.values()) and \
            (residual is None or isinstance(residual, TDEResidual)):
        return _rollout_compiled(controllers, rows, nominal, sim, trajectory, error_bound,
                                 progress, log_states, record, residual)
    return _rollout_python(controllers, rows, nominal, sim, trajectory, error_bound, progress,
                           log_states, record, residual)


class _Logs:
    """The per-period logs of a Python rollout (first dimension 0: not recorded)."""

    def __init__(self, batch: EpisodeBatch, record: tuple[str, ...], residual: bool) -> None:
        n, kend = batch.n, batch.k_end

        def buf(name: str, dim: int) -> np.ndarray:
            return np.full((kend + 1 if name in record else 0, n, dim), np.nan)

        self.obs, self.true = buf("obs", batch.obs.shape[1]), buf("true", 8)
        self.torque, self.delivered = buf("torque", 4), buf("delivered", 4)
        self.task_error = buf("task_error", 4)
        self.res_raw = np.full((kend + 1, n, 4), np.nan) if residual else None
        self.res_f = np.full((kend + 1, n, 4), np.nan) if residual else None
        self.all = [a for a in (self.obs, self.true, self.torque, self.delivered,
                                self.task_error, self.res_raw, self.res_f)
                    if a is not None and a.shape[0]]
        if self.obs.shape[0]:
            self.obs[0] = batch.obs
        if self.true.shape[0]:
            self.true[0] = batch.plant.true
        for a in (self.torque, self.delivered, self.task_error):
            if a.shape[0]:
                a[0] = 0.0  # no command before t = 0; the episode starts on the reference

    def write(self, k: int, batch: EpisodeBatch) -> None:
        """Sample k of every row (after the batch's step to t_k)."""
        for a, v in ((self.obs, batch.obs), (self.true, batch.plant.true),
                     (self.torque, batch.plant.torque[:, :4]),
                     (self.delivered, batch.plant.torque[:, 4:]),
                     (self.task_error, batch.task_error)):
            if a.shape[0]:
                a[k] = v


def _rollout_python(
    controllers: Mapping[str, Controller], rows: Sequence[Row], nominal: RobotParams | None,
    sim: SimConfig | None, trajectory: TrajectoryConfig | None, error_bound: float,
    progress: bool | str, log_states: bool, record: tuple[str, ...],
    residual: TDEResidual | None,
) -> RolloutLog:
    """:func:`rollout` with a Python controller among them: one ``predict`` per controller
    per control period on its rows, one compiled step of the whole batch."""
    batch = EpisodeBatch([r.scenario for r in rows], nominal, sim, trajectory, error_bound,
                         parallel=False)
    batch.reset(seeds=[r.seed for r in rows])
    n, kend = batch.n, batch.k_end
    groups = {name: np.array([i for i, r in enumerate(rows) if r.controller == name])
              for name in dict.fromkeys(r.controller for r in rows)}
    logs = _Logs(batch, record, residual is not None)
    if residual is not None:
        rstate = residual.initial_state(n)
        logs.res_raw[0], logs.res_f[0] = residual.update(batch.obs, rstate)
    states: dict[str, np.ndarray | None] = {name: None for name in groups}
    slog: dict[str, np.ndarray] = {}
    start = {name: np.ones(len(idx), dtype=bool) for name, idx in groups.items()}
    lost_step = np.full(n, -1, dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    crit = np.zeros((n, 3))
    action = np.zeros((n, 4))
    steps = range(kend)
    if progress:
        steps = tqdm(steps, desc=progress if isinstance(progress, str) else "rollout",
                     unit="step", mininterval=0.5, leave=False)
    for k in steps:
        for name, idx in groups.items():
            a, states[name] = controllers[name].predict(batch.obs[idx], states[name],
                                                        start[name])
            start[name][:] = False
            action[idx] = a
            if log_states:
                if name not in slog:
                    slog[name] = np.full((kend + 1, len(idx), states[name].shape[1]), np.nan)
                slog[name][k] = states[name]
        action[~alive] = 0.0
        batch.step(action)
        logs.write(k + 1, batch)
        if residual is not None:
            logs.res_raw[k + 1], logs.res_f[k + 1] = residual.update(batch.obs, rstate)
        term = np.flatnonzero(batch.terminated & alive)
        lost_step[term], status[term], crit[term] = k + 1, batch.status[term], \
            batch.criteria[term]
        alive[term] = False
        dead = ~alive
        ended = dead & (batch.terminated | batch.truncated)
        if ended.any():
            # Keep the batch stepping: restart lost rows (their log stays blank).
            batch.reset(index=np.flatnonzero(ended))
        for arr in logs.all:
            arr[k + 1, dead] = np.nan
    crit[alive] = batch.criteria[alive]
    return RolloutLog(
        rows=list(rows), t=batch.reference["t"], obs=logs.obs, true=logs.true,
        torque=logs.torque, delivered=logs.delivered, task_error=logs.task_error,
        reference=batch.reference, criteria=crit, lost_step=lost_step, status=status,
        ctrl_state=slog, sim=batch.sim, residual_raw=logs.res_raw, residual=logs.res_f,
    )


def _rollout_compiled(
    controllers: Mapping[str, Controller],
    rows: Sequence[Row],
    nominal: RobotParams | None,
    sim: SimConfig | None,
    trajectory: TrajectoryConfig | None,
    error_bound: float,
    progress: bool | str,
    log_states: bool,
    record: tuple[str, ...],
    residual: TDEResidual | None,
) -> RolloutLog:
    """:func:`rollout` of compiled controllers: one call of the compiled closed loop
    (:func:`baselines.engine.runner.run_rows`), no Python per control period.  After a row is
    lost its controller memory log is NaN too (the Python loop kept calling the law on a
    restarted episode there)."""
    logs = list(record) + (["ctrl_state"] if log_states else []) + \
        (["residual"] if residual is not None else [])
    bar = tqdm(total=1, desc=progress if isinstance(progress, str) else "rollout",
               unit="batch", disable=not progress, leave=False)
    res = run_rows([controllers[r.controller] for r in rows], [r.scenario for r in rows],
                   [r.seed for r in rows], nominal, sim, trajectory, error_bound, residual,
                   logs)
    bar.update(1)
    bar.close()
    n, k1 = len(rows), len(res.t)
    empty = {"obs": O.OBS_DIM, "true": 8, "torque": 4, "delivered": 4, "task_error": 4}
    arrays = {k: res.logs.get(k, np.full((0, n, d), np.nan)) for k, d in empty.items()}
    slog: dict[str, np.ndarray] = {}
    if log_states:
        mem = res.logs["ctrl_state"]
        for name in dict.fromkeys(r.controller for r in rows):
            idx = [i for i, r in enumerate(rows) if r.controller == name]
            slog[name] = mem[:, idx, :controllers[name].state_dim]
    assert all(a.shape[0] in (0, k1) for a in arrays.values())
    return RolloutLog(
        rows=list(rows), t=res.t, obs=arrays["obs"], true=arrays["true"],
        torque=arrays["torque"], delivered=arrays["delivered"],
        task_error=arrays["task_error"], reference=res.reference, criteria=res.criteria,
        lost_step=res.lost_step, status=res.status, ctrl_state=slog, sim=res.sim,
        residual_raw=res.logs.get("residual_raw"), residual=res.logs.get("residual"),
    )


__all__ = ["Row", "RolloutLog", "rollout"]
