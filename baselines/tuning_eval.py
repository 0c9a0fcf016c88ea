"""The fair tuning's evaluation seam: the training and validation episodes, and every gain
set of a controller on them as per-episode metrics (:func:`evaluate_gains`, the one function
the evaluation engine replaces), summarised into the objective and the rules
(:func:`summary`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines import admissibility as A
from baselines.admissibility import EpisodeMetrics
from baselines.benchmark.suite import PATHS, SuiteEpisode, load_suite
from baselines.runner import compiled, run_suite
from controllers.base import Controller
from controllers.params import TuningParams
from controllers.registry import make_controller
from schonflies_env.robot.params import ERROR_BOUND
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task.episode import EpisodeBatch

PENALTY = 10.0
"""chosen: objective offset of an inadmissible point; above any admissible median ITAE* (an
episode never lost has |e|∞ <= 0.2 rad, so ITAE <= 4 · 0.2 · 3.5²/2 = 4.9)."""
KINDS = ("bias", "loss_of_effectiveness", "drift", "intermittent")
"""The recoverable fault kinds of the suite (stuck is always unrecoverable)."""
def train_episodes(quick: bool = False, split: str = "train") -> list[SuiteEpisode]:
    """The training subset (step 2): per path the fault-free episode, the top uncertainty and
    noise levels, and per recoverable kind its level-2 and highest recoverable level
    (earliest onset of each).  ``quick``: per path only the fault-free episode and the
    level-2 bias (CI)."""
    suite = load_suite(check=False)
    out: list[SuiteEpisode] = []
    for path in PATHS:
        eps = suite.select(split=split, track="recoverable", path=path)

        def first(pred: Any, among: list[SuiteEpisode] = eps) -> list[SuiteEpisode]:
            return [e for e in among if pred(e)][:1]

        chosen = first(lambda e: e.family == "fault-free")
        if quick:
            out += chosen + first(lambda e: e.kind == "bias" and e.level == 2)
            continue
        for fam in ("uncertainty", "noise"):
            top = max((e.level or 0 for e in eps if e.family == fam), default=0)
            chosen += first(lambda e, f=fam, t=top: e.family == f and e.level == t)
        for kind in KINDS:
            of = sorted((e for e in eps if e.family == "single" and e.kind == kind),
                        key=lambda e: (e.level or 0, e.onset or 0.0))
            chosen += first(lambda e: e.level == 2, of)
            if of:
                top = max(e.level or 0 for e in of)
                if top != 2:
                    chosen += first(lambda e, t=top: e.level == t, of)
        out += chosen
    return out


def split_episodes(split: str, quick: bool = False) -> list[SuiteEpisode]:
    """All recoverable episodes of a split (``quick``: the training subset's rule on it)."""
    if quick:
        return train_episodes(True, split=split)
    return load_suite(check=False).select(split=split, track="recoverable")


def evaluate_gains(name: str, gain_sets: Sequence[dict[str, float]],
                   episodes: Sequence[SuiteEpisode], tp: TuningParams | None = None,
                   progress: bool = False) -> list[EpisodeMetrics]:
    """Every gain set of controller ``name`` on every episode: one :class:`EpisodeMetrics`
    per gain set, episodes in the given order.  A compiled law runs in the compiled suite
    runner (one call per path); any other :class:`Controller` in a batched Python loop over
    the environment's :class:`EpisodeBatch` (:func:`python_metrics`)."""
    tp = tp or TuningParams()
    ctrls = [make_controller(name, **g) for g in gain_sets]
    n, E = len(ctrls), len(episodes)
    cols = {k: np.zeros((n, E)) for k in ("itae_star", "lost", "sat", "chatter")}
    by_path: dict[str, list[int]] = {}
    for j, e in enumerate(episodes):
        by_path.setdefault(e.path, []).append(j)
    for path, idx in by_path.items():
        scs = [episodes[j].scenario for j in idx]
        if all(compiled(c) for c in ctrls):
            res = run_suite({f"{name}#{i}": c for i, c in enumerate(ctrls)}, scs,
                            trajectory=PATHS[path], progress=progress)
            part = (res.itae_star, ~np.isnan(res.loss_time),
                    res.time_at_limit / PATHS[path].duration, res.mean_dtau)
        else:
            part = python_metrics(ctrls, scs, path)
        for key, a in zip(cols, part, strict=True):
            cols[key][:, idx] = a
    budget = np.array([A.chatter_budget(e.scenario, tp) for e in episodes])
    ids = tuple(e.id for e in episodes)
    return [EpisodeMetrics(ids, cols["itae_star"][i], cols["lost"][i].astype(bool),
                           cols["sat"][i], cols["chatter"][i], budget) for i in range(n)]


def python_metrics(ctrls: Sequence[Controller], scenarios: Sequence[Scenario],
                   path: str) -> tuple[np.ndarray, ...]:
    """(ITAE*, lost, share at the limit, mean |Δτ|), each (len(ctrls), len(scenarios)), of
    Python controllers: one batch of every (controller, scenario) row, one ``predict`` per
    controller per control period on its rows, on the environment's own step (its return is
    ITAE*; the effort measures count as the compiled runner does: from the second period to
    the loss).  Temporary: the evaluation engine (issue 20) replaces this loop."""
    traj, ns = PATHS[path], len(scenarios)
    batch = EpisodeBatch(list(scenarios) * len(ctrls), None, None, traj, ERROR_BOUND,
                         parallel=False)
    batch.reset()
    n, lim = batch.n, batch.sim.tau_max * (1.0 - 1e-12)
    ret, tv, nlim = np.zeros(n), np.zeros((n, 4)), np.zeros((n, 4))
    tprev, lostk, action = np.zeros((n, 4)), np.full(n, -1), np.zeros((n, 4))
    states: list[Any] = [None] * len(ctrls)
    start = np.ones(ns, dtype=bool)
    while not batch.ended.all():
        live = ~batch.ended
        for i, c in enumerate(ctrls):
            rows = slice(i * ns, (i + 1) * ns)
            action[rows], states[i] = c.predict(batch.obs[rows], states[i], start)
        start = np.zeros(ns, dtype=bool)
        batch.step(np.where(live[:, None], action, 0.0), skip_ended=True)
        ret += np.where(live, batch.reward, 0.0)
        k = batch.k
        lost_now = live & batch.terminated
        lostk[lost_now] = k[lost_now]
        ok = live & ~batch.terminated
        u = batch.torque
        tv[ok & (k >= 2)] += np.abs(u - tprev)[ok & (k >= 2)]
        tprev[ok] = u[ok]
        nlim[ok] += np.abs(u[ok]) >= lim
    steps = np.where(lostk >= 0, lostk, batch.k_end)
    mean_dtau = tv.max(axis=1) / np.maximum(steps - 1, 1)
    share = nlim.max(axis=1) * batch.sim.sample_time / traj.duration
    shape = (len(ctrls), ns)
    return tuple(a.reshape(shape) for a in (-ret / batch.reward_scale, lostk >= 0, share,
                                             mean_dtau))


def summary(m: EpisodeMetrics, tp: TuningParams) -> dict[str, Any]:
    """Median/mean ITAE*, losses, every rule, ``admissible`` and the objective ``J``."""
    rules = A.judge(m, tp)
    ok = all(r["ok"] for r in rules.values())
    med = float(np.median(m.itae_star))
    viol = A.violation(m, tp)
    return {"median_ITAE": med, "mean_ITAE": float(np.mean(m.itae_star)),
            "n": int(m.itae_star.size), "n_lost": int(m.lost.sum()), "rules": rules,
            "admissible": ok, "violation": viol,
            "J": med if ok else PENALTY + min(viol, 100.0) + min(med, 100.0)}


def evaluate(name: str, gain_sets: Sequence[dict[str, float]],
             episodes: Sequence[SuiteEpisode], tp: TuningParams) -> list[dict[str, Any]]:
    """:func:`summary` of every gain set on ``episodes``, each with its ``gains``."""
    return [{"gains": dict(g), **summary(m, tp)}
            for g, m in zip(gain_sets, evaluate_gains(name, gain_sets, episodes, tp),
                            strict=True)]


__all__ = ["KINDS", "PENALTY", "evaluate", "evaluate_gains", "python_metrics",
           "split_episodes", "summary", "train_episodes"]
