"""The benchmark's per-episode score, ITAE*, and the state at a loss.

ITAE* is the environment's return convention (``schonflies_env/task/episode.py``, ``_post``):
the ITAE of Eq. 45 up to the loss, and from the loss step k to the last step K every period
charged as if all four joints sat at the error bound b (at the loss step itself
max(|e|_1, 4 b)), so that a run lost early costs more than one lost late and every finished
run costs less than it would lost (for a finished run ITAE* = ITAE).  It is not computed
here: the compiled runner sums the episode kernel's own rewards (``SuiteResult.itae_star`` =
-return), so the benchmark and ``gym.make`` score an episode with the same code
(``tests/baselines/test_benchmark_run.py`` compares them).

:func:`episode_records` turns a :class:`~baselines.runner.SuiteResult` on suite episodes into
:class:`~baselines.stats.EpisodeRecord` rows with this ITAE*; every table, JSON and figure
of :mod:`baselines.benchmark.run` goes through it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from baselines.benchmark.suite import SuiteEpisode
from baselines.runner import SuiteResult
from baselines.stats import EpisodeRecord
from schonflies_env.robot.dynamics import joint_model_rows
from schonflies_env.robot.params import ERROR_BOUND, HOME_POSE, RobotParams
from schonflies_env.task.trajectory import TrajectoryConfig


def group_of(ep: SuiteEpisode) -> str:
    """The fault-kind group of an episode in the per-kind tables: its fault kind, ``combo``
    for two faults, ``paper`` for Eq. 44, ``none`` for fault-free/uncertainty/noise."""
    return "combo" if ep.family == "combo" else ep.kind


def episode_records(res: SuiteResult, episodes: Sequence[SuiteEpisode],
                    labels: dict[str, str] | None = None,
                    trajectory: TrajectoryConfig | None = None,
                    error_bound: float = ERROR_BOUND) -> list[EpisodeRecord]:
    """One :class:`EpisodeRecord` per (controller, episode) of ``res``, scored by ITAE*.

    :param res: :func:`baselines.runner.run_suite` on ``[e.scenario for e in episodes]``.
    :param episodes: the suite episodes, in the order of ``res.scenarios``; an episode's
        ``id`` is the record's scenario and its ``track`` the record's track.
    :param labels: controller name -> policy name in the records (default: the names).
    :param trajectory: the path all of them ran on (default: each episode's own path).
    """
    if len(episodes) != len(res.scenarios):
        raise ValueError("one suite episode per scenario of the result")
    out = []
    for i, c in enumerate(res.controllers):
        for j, ep in enumerate(episodes):
            lt = float(res.loss_time[i, j])
            lost = not math.isnan(lt)
            out.append(EpisodeRecord(
                policy=(labels or {}).get(c, c), scenario=ep.id, track=ep.track,
                itae=float(res.itae_star[i, j]),
                lost=lost, loss_time=lt if lost else None, itase=float(res.itase[i, j]),
                iase=float(res.iase[i, j])))
    return out


def state_at_loss(true_log: np.ndarray, nominal: RobotParams | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(kinetic energy [J], peak joint speed [rad/s]) at the last sample before each loss.

    The kinetic energy ½ Θ̇ᵀ M(Θ) Θ̇ with the nominal joint-space inertia (Eq. 10 mapped to
    the joints) is what a protective stop has to dissipate when the controller gives up:
    the energy a brake absorbs and the energy of an impact, the quantities the
    collaborative-robot safety limits are written in.  The peak joint speed is reported with
    it (the motor-side view).  NaN where a run has no finite sample (lost at once).

    :param true_log: the runner's ``true`` log of the lost runs, (K+1, N, 8): Θ, Θ̇ per
        sample, NaN after the loss.
    :param nominal: the model whose inertia weighs the speeds (default: the nominal robot).
    """
    p = nominal or RobotParams()
    n = true_log.shape[1]
    ke, speed = np.full(n, np.nan), np.full(n, np.nan)
    ok = np.isfinite(true_log).all(axis=2)
    rows = [j for j in range(n) if ok[:, j].any()]
    if not rows:
        return ke, speed
    last = np.array([true_log[np.flatnonzero(ok[:, j])[-1], j] for j in rows])
    th = np.ascontiguousarray(last[:, :4])
    thd = np.ascontiguousarray(last[:, 4:])
    guess = np.ascontiguousarray(np.tile(np.asarray(HOME_POSE, dtype=np.float64), (len(rows), 1)))
    m = joint_model_rows(p.as_array(), th, thd, guess, True)
    e = 0.5 * np.einsum("ni,nij,nj->n", thd, m["M"], thd)
    ke[rows] = np.where(m["status"] == 0, e, np.nan)
    speed[rows] = np.max(np.abs(thd), axis=1)
    return ke, speed


__all__ = ["episode_records", "group_of", "state_at_loss"]
