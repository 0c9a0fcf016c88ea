"""Aggregate statistics with rliable (Agarwal et al. 2021, "Deep RL at the Edge of the
Statistical Precipice"): IQM and optimality gap with stratified-bootstrap CIs, performance
profiles, probability of improvement.

rliable wants higher-is-better scores, one matrix (runs x tasks) per policy.  Here a task is
an episode of the recoverable track (those every policy has) and a policy's score on it is
its **normalised score** s = ITAE*_baseline / ITAE*_policy (chosen: 1 = the baseline's
accuracy, 2 = half its ITAE*; a ratio, so adding a policy changes no other's scores; the
optimality gap is the mean shortfall below γ = 1, the baseline's level).  A deterministic
policy has one run per episode, so rliable's stratified bootstrap (runs resampled within
each episode) is joined by its task bootstrap (episodes resampled): the intervals are those
of the episode sample.  Every bootstrap is seeded (``ReportParams.seed``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines.report.params import ReportParams
from baselines.stats import seeded_global_random
from baselines.stats.runs import scenario_key


def score_matrices(records: Sequence[dict[str, Any]], policies: Sequence[str],
                   baseline: str) -> tuple[dict[str, np.ndarray], list[str]]:
    """policy -> (1, n_episodes) normalised scores on the recoverable episodes all share."""
    rec = [r for r in records if r["track"] == "recoverable" and not r["failed"]]
    by: dict[str, dict[str, float]] = {}
    for r in rec:
        by.setdefault(r["policy"], {})[scenario_key(r)] = r["itae_star"]
    have = [p for p in policies if p in by]
    if baseline not in by:
        return {}, []
    keys = sorted(set.intersection(*(set(by[p]) for p in have)))
    b = np.array([by[baseline][k] for k in keys])
    out = {}
    for p in have:
        x = np.array([by[p][k] for k in keys])
        out[p] = (b / np.maximum(x, np.finfo(float).tiny))[None, :]
    return out, keys


def taus(params: ReportParams) -> np.ndarray:
    """The performance profile's thresholds (log-spaced)."""
    return np.geomspace(params.tau_min, params.tau_max, int(params.n_tau))


def score_distribution(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """rliable's score distribution (``library.score_distributions``: the fraction of
    runs x tasks scoring above each τ) in one comparison, as the custom profile function
    rliable allows; rliable's np.vectorize loops over τ (0.9 ms per call at 49 thresholds,
    9 policies x 1000 replications).  ``tests/baselines/test_report.py`` checks the two agree."""
    return (np.asarray(x).reshape(-1, 1) > np.asarray(t)[None, :]).mean(axis=0)


def interval_estimates(scores: dict[str, np.ndarray], params: ReportParams
                       ) -> dict[str, dict[str, Any]]:
    """IQM, optimality gap and the performance profile (score distribution) per policy,
    with 95 % stratified-bootstrap CIs (one rliable bootstrap for all three)."""
    from rliable import library as rly
    from rliable import metrics

    t = taus(params)
    gamma = params.optimality_gamma

    def func(x: np.ndarray) -> np.ndarray:
        return np.concatenate([[metrics.aggregate_iqm(x),
                                metrics.aggregate_optimality_gap(x, gamma)],
                               score_distribution(x, t)])

    out: dict[str, dict[str, Any]] = {}
    if not scores or next(iter(scores.values())).shape[1] < 2:
        return out
    with seeded_global_random(params.seed):
        point, ci = rly.get_interval_estimates(scores, func, task_bootstrap=True,
                                               reps=int(params.rliable_reps))
    for p in scores:
        out[p] = {"iqm": [float(point[p][0]), *map(float, ci[p][:, 0])],
                  "optimality_gap": [float(point[p][1]), *map(float, ci[p][:, 1])],
                  "profile": point[p][2:].tolist(), "profile_low": ci[p][0, 2:].tolist(),
                  "profile_high": ci[p][1, 2:].tolist()}
    return out


def improvement_matrix(scores: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """P(X > Y) of rliable (``metrics.probability_of_improvement``: per episode the
    Mann-Whitney probability that a run of X scores above a run of Y, averaged over
    episodes), for every ordered pair of policies.

    With one run per episode that probability is 1, ½ or 0 as X's score is above, equal
    to or below Y's, so the matrix is evaluated in that closed form (rliable's per-episode
    Mann-Whitney costs ~1.6 ms: 40 s for 9 policies on 362 episodes); with several runs
    rliable's own function is called.  ``tests/baselines/test_report.py`` checks the two
    agree.
    """
    from rliable import metrics

    names = list(scores)
    m = np.full((len(names), len(names)), np.nan)
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            x, y = scores[a], scores[b]
            if x.shape[0] == 1 and y.shape[0] == 1:
                m[i, j] = float(np.mean((x[0] > y[0]) + 0.5 * (x[0] == y[0])))
            else:
                m[i, j] = float(metrics.probability_of_improvement(x, y))
    return names, m


__all__ = ["improvement_matrix", "interval_estimates", "score_distribution", "score_matrices",
           "taus"]
