"""Per-episode statistics of a scored suite: leaderboards with bootstrap confidence intervals.

Input is long format, one :class:`~baselines.engine.records.EpisodeRecord` (the evaluation
engine's one record type) per (policy, scenario, track), failed episodes left out: the
policy's ITAE* on that scenario (the ITAE with the termination charge, lower is better),
whether and when it lost the robot, and the other criteria.  Two tracks are scored:

* ``"recoverable"`` -- :func:`summarise`: per policy the median and mean ITAE* with
  bootstrap CIs and, against a baseline on the same scenarios (paired by scenario), the
  difference and ratio of medians (paired bootstrap), the win rate (Wilson CI) and an exact
  sign test; :func:`leaderboard_markdown` / :func:`leaderboard_json` render it.
* ``"unrecoverable"`` -- :func:`unrecoverable_summary`: the time to loss (median with a
  distribution-free CI, never-lost runs right-censored) and the fraction never lost.

A lost run never appears as a bare number in a table (:func:`format_cell`), and
:func:`box_plot` draws lost runs as markers apart from the boxes of the runs that finished.

Everything returned is a frozen dataclass of str/int/float/None/tuples with a
``to_dict()`` that :func:`json.dumps` accepts (non-finite numbers are stored as ``None``).
Only numpy, scipy and the standard library are imported at module level; matplotlib only
inside :func:`box_plot`.
"""

from __future__ import annotations

import contextlib
import math
import warnings
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from baselines.engine.records import TRACKS, EpisodeRecord, scored

REL_TOL = 1e-9
"""Default relative tolerance below which two ITAE* values are a tie (as in baselines.score)."""

# Independent random streams per (seed, policy, statistic): adding or removing a policy does
# not change the intervals of the others.
_STREAM_MEDIAN, _STREAM_MEAN, _STREAM_DIFF, _STREAM_RATIO = range(4)


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval.

    A ``None`` bound is no finite bound on that side (too few observations for one, or a
    censored order statistic); a ``None`` estimate is undefined or infinite (e.g. a median
    time to loss beyond the episode).

    :param estimate: point estimate on the full sample.
    :param low: lower confidence bound (``None``: unbounded below).
    :param high: upper confidence bound (``None``: unbounded above).
    :param method: how the bounds were obtained (e.g. ``"percentile"``, ``"wilson"``).
    """

    estimate: float | None
    low: float | None
    high: float | None
    method: str

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in [low, high], a ``None`` bound being unbounded.

        :param value: the value to test.
        """
        return ((self.low is None or self.low <= value)
                and (self.high is None or value <= self.high))


@dataclass(frozen=True)
class Comparison:
    """A policy against the baseline on the same scenarios, paired by scenario.

    :param baseline: baseline policy name.
    :param n_pairs: number of paired scenarios.
    :param median_diff: median(policy) - median(baseline) of ITAE*, paired bootstrap CI.
    :param median_ratio: median(policy) / median(baseline), paired bootstrap CI.
    :param wins: scenarios where the policy's ITAE* is lower by more than the tolerance.
    :param ties: scenarios within the relative tolerance.
    :param losses: scenarios where the policy's ITAE* is higher by more than the tolerance.
    :param win_rate: wins / n_pairs with a Wilson score CI.
    :param sign_test_p: two-sided exact sign test of wins vs losses (ties dropped).
    """

    baseline: str
    n_pairs: int
    median_diff: Interval
    median_ratio: Interval
    wins: int
    ties: int
    losses: int
    win_rate: Interval
    sign_test_p: float


@dataclass(frozen=True)
class PolicySummary:
    """ITAE* statistics of one policy on one track.

    :param policy: policy name.
    :param n: number of episodes.
    :param n_lost: number of lost episodes.
    :param median: median ITAE* with a percentile bootstrap CI.
    :param mean: mean ITAE* with a BCa bootstrap CI.
    :param comparison: against the baseline; ``None`` for the baseline itself.
    """

    policy: str
    n: int
    n_lost: int
    median: Interval
    mean: Interval
    comparison: Comparison | None


@dataclass(frozen=True)
class Summary:
    """Output of :func:`summarise`; ``policies`` is sorted by policy name.

    :param track: the track summarised.
    :param baseline: the baseline policy.
    :param confidence: confidence level of every interval.
    :param n_resamples: bootstrap resamples per interval.
    :param seed: the seed the random streams derive from.
    :param rel_tol: relative tolerance of a tie.
    :param policies: one entry per policy.
    """

    track: str
    baseline: str
    confidence: float
    n_resamples: int
    seed: int
    rel_tol: float
    policies: tuple[PolicySummary, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict, JSON-serialisable."""
        return asdict(self)


@dataclass(frozen=True)
class LossSummary:
    """Time-to-loss statistics of one policy on the unrecoverable track.

    :param policy: policy name.
    :param n: number of episodes.
    :param n_lost: number of lost episodes.
    :param never_lost: fraction of episodes never lost, with a Wilson CI.
    :param median_loss_time: median time to loss in s with a distribution-free CI; runs never
        lost count as lost after every observed loss (right-censored at the episode's end),
        so ``None`` means "beyond the episode" (the estimate: half or more never lost).
    """

    policy: str
    n: int
    n_lost: int
    never_lost: Interval
    median_loss_time: Interval


@dataclass(frozen=True)
class UnrecoverableSummary:
    """Output of :func:`unrecoverable_summary`; ``policies`` ranked best (latest loss) first.

    :param confidence: confidence level of every interval.
    :param policies: one entry per policy.
    """

    confidence: float
    policies: tuple[LossSummary, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict, JSON-serialisable."""
        return asdict(self)


# --------------------------------------------------------------------------- intervals


def _finite(x: float) -> float | None:
    """``float(x)`` if finite, else ``None`` (JSON has no inf/nan)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _median(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.median(x, axis=axis)


def _mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


def _median_diff(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.median(x, axis=axis) - np.median(y, axis=axis)


def _median_ratio(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.median(x, axis=axis) / np.median(y, axis=axis)


def _bootstrap(data: tuple[np.ndarray, ...], statistic: Callable[..., np.ndarray], *,
               paired: bool, method: str, n_resamples: int, confidence: float,
               rng: np.random.Generator) -> Interval:
    """Point estimate and bootstrap CI of ``statistic`` (vectorised along the last axis).

    Fewer than two observations give no interval; constant data (a constant statistic)
    give the degenerate interval [estimate, estimate] without resampling.  A BCa interval
    that comes out non-finite (its bias correction or acceleration undefined on a
    near-degenerate resampling distribution) falls back to the percentile interval of the
    same resamples.
    """
    estimate = _finite(statistic(*data, axis=-1))
    n = len(data[0])
    if n < 2:
        return Interval(estimate, None, None, method)
    if all(np.ptp(d) == 0 for d in data):
        return Interval(estimate, estimate, estimate, method)
    common = dict(vectorized=True, paired=paired, axis=-1, confidence_level=confidence)
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap(data, statistic, n_resamples=n_resamples, method=method,
                              rng=rng, **common)
        low, high = res.confidence_interval
        if method.lower() == "bca" and not (np.isfinite(low) and np.isfinite(high)):
            res = stats.bootstrap(data, statistic, n_resamples=0, method="percentile",
                                  bootstrap_result=res, **common)
            low, high = res.confidence_interval
            method = "percentile (BCa undefined)"
    return Interval(estimate, _snap(_finite(low), estimate), _snap(_finite(high), estimate),
                    method)


@contextlib.contextmanager
def seeded_global_random(seed: int) -> Iterator[None]:
    """numpy's global random state seeded for rliable's bootstrap and restored after it.

    rliable 1.2 hands its ``random_state`` to arch 7, whose bootstrap ignores it (measured:
    two calls with ``RandomState(0)`` differ) and draws from numpy's global state, so that is
    the one to seed for a reproducible aggregate (the report's and the RL table's)."""
    saved = np.random.get_state()  # noqa: NPY002 (the legacy global state is what arch reads)
    np.random.seed(seed)  # noqa: NPY002
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch: random_state deprecated
            yield
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def _snap(bound: float | None, estimate: float | None) -> float | None:
    """A bound within rounding (1e-12 relative) of the estimate is the estimate: the
    percentile's interpolation between resampled statistics equal to it can be an ulp off."""
    if bound is not None and estimate is not None and math.isclose(bound, estimate,
                                                                   rel_tol=1e-12, abs_tol=0.0):
        return estimate
    return bound


def median_ci(x: Sequence[float] | np.ndarray, *, n_resamples: int = 9999,
              confidence: float = 0.95, rng: np.random.Generator | None = None) -> Interval:
    """Median with a percentile bootstrap CI.

    Percentile rather than BCa: the median is not a smooth statistic, so BCa's jackknife
    estimate of the acceleration is unreliable for it, and its bias correction is distorted
    by the many resamples that reproduce the sample median exactly (the resampled median
    takes only a few distinct values).  The percentile interval of the median is
    transformation-respecting (the same interval on the log scale of ITAE*, which spans
    decades) and in the tests of ``tests/baselines/test_stats.py`` covers at its nominal rate.

    :param x: the sample.
    :param n_resamples: bootstrap resamples.
    :param confidence: two-sided confidence level.
    :param rng: random generator (a fresh seeded one, ``default_rng(0)``, if ``None``).
    """
    x = np.asarray(x, dtype=float)
    return _bootstrap((x,), _median, paired=False, method="percentile", n_resamples=n_resamples,
                      confidence=confidence, rng=rng or np.random.default_rng(0))


def mean_ci(x: Sequence[float] | np.ndarray, *, n_resamples: int = 9999,
            confidence: float = 0.95, rng: np.random.Generator | None = None) -> Interval:
    """Mean with a BCa bootstrap CI.

    BCa rather than percentile: the mean is smooth, so BCa's bias and skewness (acceleration)
    corrections are well defined and make it second-order accurate; on right-skewed data
    like ITAE* (lognormal-like, with heavy lost-run charges) the percentile interval of the
    mean undercovers markedly (0.875 against BCa's 0.915 for lognormal sigma = 1, n = 40,
    in a 200-run check; BCa still undercovers slightly, about 0.915 also at sigma = 0.5).
    Falls back to the percentile interval where BCa is undefined.

    :param x: the sample.
    :param n_resamples: bootstrap resamples.
    :param confidence: two-sided confidence level.
    :param rng: random generator (a fresh seeded one, ``default_rng(0)``, if ``None``).
    """
    x = np.asarray(x, dtype=float)
    return _bootstrap((x,), _mean, paired=False, method="BCa", n_resamples=n_resamples,
                      confidence=confidence, rng=rng or np.random.default_rng(0))


def paired_median_diff_ci(policy: Sequence[float] | np.ndarray,
                          baseline: Sequence[float] | np.ndarray, *, n_resamples: int = 9999,
                          confidence: float = 0.95,
                          rng: np.random.Generator | None = None) -> Interval:
    """median(policy) - median(baseline) with a paired percentile bootstrap CI.

    ``policy[i]`` and ``baseline[i]`` are the same scenario; scenarios are resampled with
    both values together, which keeps the (usually strong) correlation between policies
    across scenarios of different difficulty and so gives a narrower, correct interval.
    This is the difference of the medians, not the median of the per-scenario differences;
    the per-scenario view is the win rate and sign test.

    :param policy: ITAE* of the policy, one per scenario.
    :param baseline: ITAE* of the baseline on the same scenarios, same order.
    :param n_resamples: bootstrap resamples.
    :param confidence: two-sided confidence level.
    :param rng: random generator (a fresh seeded one, ``default_rng(0)``, if ``None``).
    """
    p, b = _pair_arrays(policy, baseline)
    return _bootstrap((p, b), _median_diff, paired=True, method="percentile",
                      n_resamples=n_resamples, confidence=confidence,
                      rng=rng or np.random.default_rng(0))


def paired_median_ratio_ci(policy: Sequence[float] | np.ndarray,
                           baseline: Sequence[float] | np.ndarray, *, n_resamples: int = 9999,
                           confidence: float = 0.95,
                           rng: np.random.Generator | None = None) -> Interval:
    """median(policy) / median(baseline) with a paired percentile bootstrap CI.

    Scale-free companion of :func:`paired_median_diff_ci` (same resampling); ``None``
    where the baseline's median is zero.

    :param policy: ITAE* of the policy, one per scenario.
    :param baseline: ITAE* of the baseline on the same scenarios, same order.
    :param n_resamples: bootstrap resamples.
    :param confidence: two-sided confidence level.
    :param rng: random generator (a fresh seeded one, ``default_rng(0)``, if ``None``).
    """
    p, b = _pair_arrays(policy, baseline)
    return _bootstrap((p, b), _median_ratio, paired=True, method="percentile",
                      n_resamples=n_resamples, confidence=confidence,
                      rng=rng or np.random.default_rng(0))


def median_paired_ratio_ci(policy: Sequence[float] | np.ndarray,
                           baseline: Sequence[float] | np.ndarray, *, n_resamples: int = 9999,
                           confidence: float = 0.95,
                           rng: np.random.Generator | None = None) -> Interval:
    """The median over scenarios of ITAE*(policy) / ITAE*(baseline), scenario by scenario,
    with a percentile bootstrap CI over the scenarios (< 1: the policy is better on the
    typical scenario; the verdict-stability table's statistic).

    :param policy: ITAE* of the policy, one per scenario (> 0).
    :param baseline: ITAE* of the baseline on the same scenarios, same order (> 0).
    """
    p, b = _pair_arrays(policy, baseline)
    if np.any(b <= 0) or np.any(p < 0):
        raise ValueError("per-scenario ratios need ITAE* >= 0 and a baseline > 0")
    return _bootstrap((p / b,), lambda r, axis=-1: np.median(r, axis=axis), paired=False,
                      method="percentile", n_resamples=n_resamples, confidence=confidence,
                      rng=rng or np.random.default_rng(0))


def _pair_arrays(policy: Sequence[float] | np.ndarray,
                 baseline: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(policy, dtype=float)
    b = np.asarray(baseline, dtype=float)
    if p.shape != b.shape or p.ndim != 1:
        raise ValueError(f"paired samples need equal 1-D shapes, got {p.shape} and {b.shape}")
    return p, b


def win_counts(policy: Sequence[float] | np.ndarray, baseline: Sequence[float] | np.ndarray,
               rel_tol: float = REL_TOL) -> tuple[int, int, int]:
    """(wins, ties, losses) of the policy against the baseline, scenario by scenario.

    A win is ``baseline - policy > rel_tol * max(|policy|, |baseline|)`` (lower ITAE* is
    better), a loss the mirror image, a tie anything within the tolerance; symmetric, so
    swapping the roles swaps wins and losses.

    :param policy: ITAE* of the policy, one per scenario.
    :param baseline: ITAE* of the baseline on the same scenarios, same order.
    :param rel_tol: relative tolerance of a tie.
    """
    p, b = _pair_arrays(policy, baseline)
    tol = rel_tol * np.maximum(np.abs(p), np.abs(b))
    wins = int(np.sum(b - p > tol))
    losses = int(np.sum(p - b > tol))
    return wins, len(p) - wins - losses, losses


def wilson_ci(k: int, n: int, confidence: float = 0.95) -> Interval:
    """Proportion k/n with a Wilson score CI (``None`` bounds for n = 0).

    Wilson rather than a bootstrap: for a binomial proportion it is exact in form, stays
    inside [0, 1], keeps its coverage near nominal for small n and proportions near 0 or 1
    (where a bootstrap of 0/1 outcomes collapses to [0, 0] or [1, 1]), and needs no
    resampling.

    :param k: successes.
    :param n: trials.
    :param confidence: two-sided confidence level.
    """
    if n == 0:
        return Interval(None, None, None, "wilson")
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return Interval(k / n, float(ci.low), float(ci.high), "wilson")


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test p-value of wins vs losses (ties already dropped).

    :param wins: scenarios the policy won.
    :param losses: scenarios the policy lost.
    """
    if wins + losses == 0:
        return 1.0
    return float(stats.binomtest(wins, wins + losses, 0.5).pvalue)


def median_order_ci(x: Sequence[float] | np.ndarray, confidence: float = 0.95) -> Interval:
    """Median with the distribution-free order-statistic CI [x_(l), x_(n+1-l)].

    l is the largest rank with P(Bin(n, 1/2) <= l - 1) <= (1 - confidence) / 2, so the
    coverage is at least ``confidence`` for any continuous distribution.  Only ranks enter,
    so right-censored values (``inf``: above every observed one) are handled exactly; an
    infinite bound is reported as ``None``, as are both bounds when n is too small for any l.

    :param x: the sample; ``inf`` for a right-censored observation.
    :param confidence: two-sided confidence level.
    """
    xs = np.sort(np.asarray(x, dtype=float))
    n = len(xs)
    if n == 0:
        return Interval(None, None, None, "order statistics")
    estimate = _finite(np.median(xs))
    cdf = stats.binom.cdf(np.arange(n), n, 0.5)
    ok = np.flatnonzero(cdf <= (1 - confidence) / 2)
    if len(ok) == 0:
        return Interval(estimate, None, None, "order statistics")
    l = int(ok[-1]) + 1  # 1-based rank
    return Interval(estimate, _finite(xs[l - 1]), _finite(xs[n - l]), "order statistics")


# --------------------------------------------------------------------------- summaries


def _rng(seed: int, policy: str, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(policy.encode()), stream])


def _group(records: Iterable[EpisodeRecord], track: str) -> dict[str, dict[str, EpisodeRecord]]:
    """policy -> scenario -> record on ``track``; ValueError on a duplicated pair."""
    if track not in TRACKS:
        raise ValueError(f"track must be one of {TRACKS}, got {track!r}")
    groups: dict[str, dict[str, EpisodeRecord]] = {}
    duplicates: list[str] = []
    for r in scored(records):
        if r.track != track:
            continue
        by_scenario = groups.setdefault(r.policy, {})
        if r.scenario in by_scenario:
            duplicates.append(f"{r.policy}/{r.scenario}")
        by_scenario[r.scenario] = r
    if duplicates:
        raise ValueError(f"duplicated (policy, scenario) records on the {track} track: "
                         f"{sorted(set(duplicates))}")
    if not groups:
        raise ValueError(f"no records on the {track} track")
    return groups


def summarise(records: Iterable[EpisodeRecord], baseline: str, track: str = "recoverable",
              n_resamples: int = 9999, confidence: float = 0.95, seed: int = 0,
              rel_tol: float = REL_TOL) -> Summary:
    """ITAE* statistics per policy on one track, each policy paired with ``baseline``.

    Every policy must have exactly one record on each scenario the baseline has, and no
    others: the comparison is paired by scenario, and an incomplete or duplicated pairing
    raises ValueError naming the offending policies and scenarios.  Lost runs enter with
    their ITAE* (termination charge included) -- the number the policies are ranked by.

    Intervals: median -- percentile bootstrap (:func:`median_ci`); mean -- BCa bootstrap
    (:func:`mean_ci`); difference and ratio of medians -- paired percentile bootstrap over
    scenarios; win rate -- Wilson; plus the exact sign test.  Each interval draws from its
    own stream ``default_rng([seed, crc32(policy), statistic])``: the same seed gives the
    same summary, and adding a policy leaves the others' intervals unchanged.

    :param records: episode records (other tracks are ignored).
    :param baseline: name of the baseline policy.
    :param track: ``"recoverable"`` or ``"unrecoverable"``.
    :param n_resamples: bootstrap resamples per interval.
    :param confidence: two-sided confidence level of every interval.
    :param seed: non-negative integer seed.
    :param rel_tol: relative tolerance of a tie in the win rate.
    """
    groups = _group(records, track)
    if baseline not in groups:
        raise ValueError(f"baseline {baseline!r} has no records on the {track} track "
                         f"(policies: {sorted(groups)})")
    scenarios = sorted(groups[baseline])
    problems = []
    for policy, by_scenario in sorted(groups.items()):
        missing = sorted(set(scenarios) - set(by_scenario))
        extra = sorted(set(by_scenario) - set(scenarios))
        if missing:
            problems.append(f"{policy} lacks scenarios {missing}")
        if extra:
            problems.append(f"{policy} has scenarios the baseline lacks {extra}")
    if problems:
        raise ValueError(f"unpaired records against baseline {baseline!r} on the {track} "
                         "track: " + "; ".join(problems))

    kw = dict(n_resamples=n_resamples, confidence=confidence)
    b = np.array([groups[baseline][s].itae_star for s in scenarios])
    out = []
    for policy, by_scenario in sorted(groups.items()):
        recs = [by_scenario[s] for s in scenarios]
        x = np.array([r.itae_star for r in recs])
        comparison = None
        if policy != baseline:
            wins, ties, losses = win_counts(x, b, rel_tol)
            comparison = Comparison(
                baseline=baseline, n_pairs=len(x),
                median_diff=paired_median_diff_ci(x, b, rng=_rng(seed, policy, _STREAM_DIFF),
                                                  **kw),
                median_ratio=paired_median_ratio_ci(
                    x, b, rng=_rng(seed, policy, _STREAM_RATIO), **kw),
                wins=wins, ties=ties, losses=losses,
                win_rate=wilson_ci(wins, len(x), confidence),
                sign_test_p=sign_test(wins, losses))
        out.append(PolicySummary(
            policy=policy, n=len(x), n_lost=sum(r.lost for r in recs),
            median=median_ci(x, rng=_rng(seed, policy, _STREAM_MEDIAN), **kw),
            mean=mean_ci(x, rng=_rng(seed, policy, _STREAM_MEAN), **kw),
            comparison=comparison))
    return Summary(track=track, baseline=baseline, confidence=confidence,
                   n_resamples=n_resamples, seed=seed, rel_tol=rel_tol, policies=tuple(out))


def unrecoverable_summary(records: Iterable[EpisodeRecord],
                          confidence: float = 0.95) -> UnrecoverableSummary:
    """Time to loss per policy on the unrecoverable track (later is better).

    A run never lost is right-censored at the episode's end, after every observed loss: it
    enters the median as ``inf``, so the median and its order-statistic CI
    (:func:`median_order_ci`) are exact under censoring; ``None`` reads "beyond the
    episode".  The fraction never lost gets a Wilson CI.  Ranked by median time to loss
    (censored = best), then by fraction never lost, then by name.

    :param records: episode records (other tracks are ignored).
    :param confidence: two-sided confidence level.
    """
    groups = _group(records, "unrecoverable")
    out = []
    for policy, by_scenario in groups.items():
        recs = list(by_scenario.values())
        t = np.array([r.lost_at if r.lost else math.inf for r in recs], dtype=float)
        n_lost = int(np.sum(np.isfinite(t)))
        out.append(LossSummary(policy=policy, n=len(recs), n_lost=n_lost,
                               never_lost=wilson_ci(len(recs) - n_lost, len(recs), confidence),
                               median_loss_time=median_order_ci(t, confidence)))

    def key(s: LossSummary) -> tuple[float, float, str]:
        m = s.median_loss_time.estimate
        return (-(math.inf if m is None else m), -(s.never_lost.estimate or 0.0), s.policy)

    return UnrecoverableSummary(confidence=confidence, policies=tuple(sorted(out, key=key)))


# --------------------------------------------------------------------------- formatting


def format_number(x: float | None, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, fixed notation in [1e-3, 1e6), else e-notation.

    :param x: the number (``None`` or non-finite -> ``"—"``).
    :param digits: significant digits (integer parts longer than that are kept whole).
    """
    if x is None or not math.isfinite(x):
        return "—"
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if not -3 <= mag < 6:
        return f"{x:.{digits - 1}e}"
    decimals = max(0, digits - 1 - mag)
    s = f"{x:.{decimals}f}"
    # rounding may carry into a new digit (9.996 -> 10.00): redo with one decimal less
    if decimals > 0 and len(s.lstrip("-").replace(".", "").lstrip("0")) > digits:
        s = f"{x:.{decimals - 1}f}"
    return s


def format_cell(itae: float, lost: bool, loss_time: float | None, digits: int = 4) -> str:
    """Table cell of one episode: its ITAE*, or ``"lost at 1.234 s"`` for a lost run.

    A lost run's ITAE* is an artefact of the termination charge, so it is never shown as a
    bare number.

    :param itae: ITAE* of the episode.
    :param lost: whether the episode lost the robot.
    :param loss_time: time of loss in s (``None`` if unknown; the cell then reads "lost").
    :param digits: significant digits of a finished run's ITAE*.
    """
    if lost:
        return "lost" if loss_time is None else f"lost at {loss_time:.3f} s"
    return format_number(itae, digits)


def format_interval(iv: Interval | None, digits: int = 3) -> str:
    """``estimate [low, high]`` of an interval (``—`` for None or an undefined estimate)."""
    if iv is None or iv.estimate is None:
        return "—"
    return (f"{format_number(iv.estimate, digits)} "
            f"[{format_number(iv.low, digits)}, {format_number(iv.high, digits)}]")


def _fmt_rate(iv: Interval) -> str:
    if iv.estimate is None:
        return "—"

    def pct(v: float | None) -> str:
        return "—" if v is None else f"{100 * v:.0f}"

    return f"{pct(iv.estimate)} % [{pct(iv.low)}, {pct(iv.high)}]"


def _fmt_p(p: float) -> str:
    return format_number(p, 2) if p >= 1e-3 else f"{p:.1e}"


def _ranked(summary: Summary, admissible: Mapping[str, bool | None] | None = None
            ) -> list[PolicySummary]:
    """Best median first; with ``admissible``, the admissible policies (and those not
    judged, None) ranked before the inadmissible ones."""
    adm = admissible or {}

    def key(s: PolicySummary) -> tuple[bool, float, float, str]:
        med, mean = s.median.estimate, s.mean.estimate
        return (adm.get(s.policy) is False, math.inf if med is None else med,
                math.inf if mean is None else mean, s.policy)

    return sorted(summary.policies, key=key)


def leaderboard_markdown(summary: Summary,
                         admissible: Mapping[str, bool | None] | None = None) -> str:
    """Markdown leaderboard of :func:`summarise`, one row per policy, best median first;
    with ``admissible`` (policy -> the admissibility rules' verdict), inadmissible policies
    are marked and ranked apart, after every admissible one.

    Columns: policy, episodes, lost, median and mean ITAE* [CI], difference of medians vs
    the baseline [CI], win rate vs the baseline [Wilson CI] with W/T/L counts, sign-test p.

    :param summary: output of :func:`summarise`.
    """
    ci = f"{100 * summary.confidence:g} % CI"
    base = summary.baseline
    lines = [
        f"ITAE* on the {summary.track} track (lower is better); baseline: {base}.",
        "",
        f"| policy | episodes | lost | median ITAE* [{ci}] | mean ITAE* [{ci}] "
        f"| Δmedian vs {base} [{ci}] | win rate vs {base} [{ci}] (W/T/L) | sign-test p |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in _ranked(summary, admissible):
        c = s.comparison
        if c is None:
            name, diff, win, p = f"{s.policy} (baseline)", "—", "—", "—"
        else:
            name, diff, p = s.policy, format_interval(c.median_diff), _fmt_p(c.sign_test_p)
            win = f"{_fmt_rate(c.win_rate)} ({c.wins}/{c.ties}/{c.losses})"
        if (admissible or {}).get(s.policy) is False:
            name += " — inadmissible"
        lines.append(f"| {name} | {s.n} | {s.n_lost} | {format_interval(s.median)} "
                     f"| {format_interval(s.mean)} | {diff} | {win} | {p} |")
    return "\n".join(lines) + "\n"


def leaderboard_json(summary: Summary,
                     admissible: Mapping[str, bool | None] | None = None) -> dict[str, Any]:
    """JSON-serialisable leaderboard: the run's settings and one row per policy, best first.

    Each row holds ``policy``, ``baseline`` (bool), ``episodes``, ``lost``, ``median`` and
    ``mean`` (``{estimate, low, high, method}``) and ``vs_baseline`` (``None`` for the
    baseline, else the :class:`Comparison` as a dict).

    :param summary: output of :func:`summarise`.
    """
    rows = []
    for s in _ranked(summary, admissible):
        rows.append({
            "policy": s.policy, "baseline": s.comparison is None, "episodes": s.n,
            "admissible": (admissible or {}).get(s.policy),
            "lost": s.n_lost, "median": asdict(s.median), "mean": asdict(s.mean),
            "vs_baseline": None if s.comparison is None else asdict(s.comparison)})
    settings = {k: v for k, v in summary.to_dict().items() if k != "policies"}
    return {**settings, "rows": rows}


def unrecoverable_markdown(summary: UnrecoverableSummary) -> str:
    """Markdown table of :func:`unrecoverable_summary`, latest median loss first.

    :param summary: output of :func:`unrecoverable_summary`.
    """
    ci = f"{100 * summary.confidence:g} % CI"
    lines = [
        "Time to loss on the unrecoverable track (later is better; "
        "\"beyond\" = not lost within the episode).",
        "",
        f"| policy | episodes | lost | never lost [{ci}] | median time to loss, s [{ci}] |",
        "|---|---:|---:|---:|---:|",
    ]
    for s in summary.policies:
        m = s.median_loss_time
        # a None bound is a censored order statistic (beyond the episode), unless both are
        # None: too few episodes for any distribution-free interval
        med, lo, hi = (("beyond" if v is None else format_number(v, 4))
                       for v in (m.estimate, m.low, m.high))
        bounds = "[—]" if m.low is None and m.high is None else f"[{lo}, {hi}]"
        lines.append(f"| {s.policy} | {s.n} | {s.n_lost} | {_fmt_rate(s.never_lost)} "
                     f"| {med} {bounds} |")
    return "\n".join(lines) + "\n"


def scenario_table_markdown(records: Iterable[EpisodeRecord], track: str = "recoverable",
                            policies: Sequence[str] | None = None) -> str:
    """Per-scenario Markdown table (rows scenarios, columns policies), cells by
    :func:`format_cell`; a missing episode reads "—".

    :param records: episode records (other tracks are ignored).
    :param track: ``"recoverable"`` or ``"unrecoverable"``.
    :param policies: column order (default: sorted names).
    """
    groups = _group(records, track)
    cols = list(policies) if policies is not None else sorted(groups)
    scenarios = sorted({s for g in groups.values() for s in g})
    lines = ["| scenario | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for sc in scenarios:
        cells = []
        for p in cols:
            r = groups.get(p, {}).get(sc)
            cells.append("—" if r is None else format_cell(r.itae_star, r.lost, r.lost_at))
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- plot


def box_data(records: Iterable[EpisodeRecord],
             track: str = "recoverable") -> list[tuple[str, np.ndarray, np.ndarray]]:
    """What :func:`box_plot` draws: per policy (ranked by median ITAE* of all its runs, as
    the leaderboard), the ITAE* of the runs that finished (the box) and the loss times of
    the lost runs (markers only, never box values).

    :param records: episode records (other tracks are ignored).
    :param track: ``"recoverable"`` or ``"unrecoverable"``.
    """
    groups = _group(records, track)
    rows = []
    for policy, by_scenario in groups.items():
        recs = [by_scenario[s] for s in sorted(by_scenario)]
        finished = np.array([r.itae_star for r in recs if not r.lost], dtype=float)
        lost = np.array([r.lost_at for r in recs if r.lost], dtype=float)
        rows.append((float(np.median([r.itae_star for r in recs])), policy, finished, lost))
    rows.sort(key=lambda row: (row[0], row[1]))
    return [(policy, finished, lost) for _, policy, finished, lost in rows]


def box_plot(records: Iterable[EpisodeRecord], path: str | Path,
             track: str = "recoverable") -> Path:
    """Box plot of ITAE* per policy on a log scale, lost runs apart as markers at the top.

    Boxes (and the faint points over them) hold only the runs that finished; each lost run
    is an ``x`` in a band above the boxes, labelled "lost (k)", never a box value.  Drawn on
    a bare :class:`matplotlib.figure.Figure` (Agg canvas), so no pyplot backend is touched.

    :param records: episode records (other tracks are ignored).
    :param path: output image path (format from its suffix).
    :param track: ``"recoverable"`` or ``"unrecoverable"``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    data = box_data(records, track)
    finished_all = np.concatenate([f for _, f, _ in data])
    positive = finished_all[finished_all > 0]
    floor = positive.min() / 10 if len(positive) else 1e-3
    top = positive.max() if len(positive) else 1.0
    y_lost = top * 4  # the lost band, well above every box on the log axis

    fig = Figure(figsize=(max(4.0, 1.1 * len(data) + 2), 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    jitter = np.random.default_rng(0)
    positions = np.arange(1, len(data) + 1)
    boxed = [(i + 1, np.maximum(f, floor)) for i, (_, f, _) in enumerate(data) if len(f)]
    if boxed:
        ax.boxplot([f for _, f in boxed], positions=[p for p, _ in boxed], widths=0.5,
                   showfliers=False, medianprops={"color": "tab:blue"})
        for p, f in boxed:
            ax.plot(p + jitter.uniform(-0.12, 0.12, len(f)), f, ".", color="0.3", alpha=0.4,
                    ms=4)
    for i, (_, _, lost) in enumerate(data):
        p = i + 1
        if len(lost):
            ax.plot(p + jitter.uniform(-0.15, 0.15, len(lost)), np.full(len(lost), y_lost),
                    "x", color="tab:red", ms=7)
            ax.annotate(f"lost ({len(lost)})", (p, y_lost), xytext=(0, 8),
                        textcoords="offset points", ha="center", color="tab:red", fontsize=8)
    ax.axhline(top * 2, color="0.5", ls="--", lw=0.8)
    ax.set_yscale("log")
    ax.set_ylim(floor, y_lost * 3)
    ax.set_xticks(positions, [p for p, _, _ in data], rotation=30, ha="right")
    ax.set_ylabel("ITAE* (finished runs)")
    ax.set_title(f"ITAE* per policy, {track} track", fontsize=10)
    ax.text(0.01, y_lost, "lost", transform=ax.get_yaxis_transform(), va="center",
            color="tab:red", fontsize=8)
    ax.grid(axis="y", alpha=0.3, which="both")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
