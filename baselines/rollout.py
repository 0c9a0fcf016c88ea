"""Closed-loop runs of analytic controllers through
:class:`schonflies_env.task.episode.EpisodeBatch`, logged for the figures.

One batch holds every (controller, scenario, seed) row of an experiment.  When every
controller is one of the compiled laws (the registered ones), the whole batch runs in the
compiled closed loop of :mod:`baselines.engine.runner` (no Python per control period);
otherwise it runs on the engine's one Python episode loop
(:func:`baselines.engine.loop.run_vector`), each controller called once per step on its own
rows (its ``predict`` is vectorised over them) and the logs kept by a meter of that loop, so
a whole comparison costs one compiled plant step plus one ``predict`` per controller per
control period.  The log keeps what the metrics, the fault detector and the figures need:
the observations (what the controllers saw), the true joint state, the saturated and the
delivered torque, and the task-space error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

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
    """The per-period logs of a Python rollout (first dimension 0: not recorded), filled as a
    meter of the engine's vector loop (:func:`baselines.engine.loop.run_vector`): sample 0
    at the reset, sample k after period k; a row's samples are NaN from its loss on, and its
    loss step, plant status and Eq. 45 criteria are kept as it ends."""

    def __init__(self, batch: EpisodeBatch, record: tuple[str, ...],
                 residual: TDEResidual | None, bar: Any = None) -> None:
        n, kend = batch.n, batch.k_end

        def buf(name: str, dim: int) -> np.ndarray:
            return np.full((kend + 1 if name in record else 0, n, dim), np.nan)

        self.batch, self.residual, self.bar = batch, residual, bar
        self.obs, self.true = buf("obs", batch.obs.shape[1]), buf("true", 8)
        self.torque, self.delivered = buf("torque", 4), buf("delivered", 4)
        self.task_error = buf("task_error", 4)
        self.res_raw = np.full((kend + 1, n, 4), np.nan) if residual else None
        self.res_f = np.full((kend + 1, n, 4), np.nan) if residual else None
        self.all = [a for a in (self.obs, self.true, self.torque, self.delivered,
                                self.task_error, self.res_raw, self.res_f)
                    if a is not None and a.shape[0]]
        self.k = 0
        self.alive = np.ones(n, dtype=bool)
        self.lost_step = np.full(n, -1, dtype=np.int64)
        self.status = np.zeros(n, dtype=np.int64)
        self.crit = np.zeros((n, 3))
        if self.obs.shape[0]:
            self.obs[0] = batch.obs
        if self.true.shape[0]:
            self.true[0] = batch.plant.true
        for a in (self.torque, self.delivered, self.task_error):
            if a.shape[0]:
                a[0] = 0.0  # no command before t = 0; the episode starts on the reference
        if residual is not None:
            self.rstate = residual.initial_state(n)
            self.res_raw[0], self.res_f[0] = residual.update(batch.obs, self.rstate)

    def __call__(self, batch: EpisodeBatch, periods: int) -> None:
        """Sample k of every row (after the batch's period to t_k, before a restart)."""
        self.k += 1
        k = self.k
        for a, v in ((self.obs, batch.obs), (self.true, batch.plant.true),
                     (self.torque, batch.plant.torque[:, :4]),
                     (self.delivered, batch.plant.torque[:, 4:]),
                     (self.task_error, batch.task_error)):
            if a.shape[0]:
                a[k] = v
        if self.residual is not None:
            self.res_raw[k], self.res_f[k] = self.residual.update(batch.obs, self.rstate)
        term = np.flatnonzero(batch.terminated & self.alive)
        self.lost_step[term], self.status[term] = k, batch.status[term]
        self.crit[term] = batch.criteria[term]
        self.alive[term] = False
        done = self.alive & batch.truncated  # the reference's end: the criteria so far
        self.crit[done] = batch.criteria[done]
        for arr in self.all:
            arr[k, ~self.alive] = np.nan
        if self.bar is not None:
            self.bar.update(1)


class _Rows:
    """The rollout's controllers as one policy of the vector loop: per control period one
    ``predict`` per controller on its rows (its memory logged per step when ``slog`` is)."""

    def __init__(self, controllers: Mapping[str, Controller], rows: Sequence[Row],
                 log_states: bool) -> None:
        self.controllers = controllers
        self.groups = {name: np.array([i for i, r in enumerate(rows) if r.controller == name])
                       for name in dict.fromkeys(r.controller for r in rows)}
        self.states: dict[str, np.ndarray | None] = {name: None for name in self.groups}
        self.slog: dict[str, np.ndarray] | None = {} if log_states else None
        self.kend, self.k = 0, 0  # kend: the batch's periods (known after its reset)
        self.action = np.zeros((len(rows), 4))

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        for name, idx in self.groups.items():
            start = np.asarray(episode_start, dtype=bool)[idx]
            a, st = self.controllers[name].predict(observation[idx], self.states[name], start)
            self.states[name] = st
            self.action[idx] = a
            if self.slog is not None:
                if name not in self.slog:
                    self.slog[name] = np.full((self.kend + 1, len(idx), st.shape[1]), np.nan)
                self.slog[name][self.k] = st
        self.k += 1
        return self.action.copy(), None


def _rollout_python(
    controllers: Mapping[str, Controller], rows: Sequence[Row], nominal: RobotParams | None,
    sim: SimConfig | None, trajectory: TrajectoryConfig | None, error_bound: float,
    progress: bool | str, log_states: bool, record: tuple[str, ...],
    residual: TDEResidual | None,
) -> RolloutLog:
    """:func:`rollout` with a Python controller among them, on the engine's one Python
    episode loop (:func:`baselines.engine.loop.run_vector`: one batch of every row, one
    ``predict`` per controller per control period on its rows, the logs as its meter).  A
    lost row's samples are NaN from its loss on, its controller memory log too."""
    from baselines.engine.loop import run_vector
    from baselines.engine.policies import Policy

    traj = trajectory or TrajectoryConfig()
    eps = [_episode(r, i) for i, r in enumerate(rows)]
    agent = _Rows(controllers, rows, log_states)
    bar = tqdm(desc=progress if isinstance(progress, str) else "rollout", unit="step",
               mininterval=0.5, leave=False, disable=not progress)
    made: list[_Logs] = []

    def meter(batch: EpisodeBatch) -> _Logs:  # after the reset, before the first predict
        agent.kend = bar.total = batch.k_end
        made.append(_Logs(batch, record, residual, bar))
        return made[-1]

    pol = Policy("rollout", "<rollout rows>", "python", agent,
                 {"nominal": nominal, "sim": sim, "error_bound": error_bound})
    try:
        run_vector(pol, eps, traj, task=False, meters=[meter])
    finally:
        bar.close()
    logs, batch = made[0], made[0].batch
    slog = agent.slog or {}
    for name, idx in agent.groups.items():  # the memory of a lost row: NaN from its loss on
        for j, i in enumerate(idx):
            if name in slog and logs.lost_step[i] >= 0:
                slog[name][logs.lost_step[i]:, j] = np.nan
    return RolloutLog(
        rows=list(rows), t=batch.reference["t"], obs=logs.obs, true=logs.true,
        torque=logs.torque, delivered=logs.delivered, task_error=logs.task_error,
        reference=batch.reference, criteria=logs.crit, lost_step=logs.lost_step,
        status=logs.status, ctrl_state=slog, sim=batch.sim, residual_raw=logs.res_raw,
        residual=logs.res_f,
    )


def _episode(row: Row, i: int) -> Any:
    """A row as a suite episode of the engine: its scenario with the row's noise seed (the
    plant's rule: the row's, else the scenario's, else 0)."""
    from baselines.suites.benchmark import SuiteEpisode

    sc = row.scenario
    seed = row.seed if row.seed is not None else (sc.seed if sc.seed is not None else 0)
    kind = "+".join(sorted({f.kind for f in sc.faults})) or "none"
    return SuiteEpisode(id=row.label or f"row-{i}", split="rollout", family="rollout",
                        kind=kind, level=None, magnitude=None, onset=None, path=None,
                        track="recoverable", seed=int(seed),
                        scenario=dataclasses.replace(sc, seed=int(seed)), feasibility={})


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
