"""The leaderboard's data: the records embedded for the page's filters, and the confidence
intervals of :mod:`baselines.stats` for the views the page can show them for.

The page recomputes each policy's point values (episodes, lost, median ITAE*, win rate and
probability of improvement against the baseline, chatter, saturation share) from the
embedded records for any combination of filters.  Bootstrap intervals are not recomputed
in the browser: they are the project's own (:func:`baselines.stats.summarise` for the whole
recoverable track, the benchmark's numbers; :func:`baselines.stats.median_ci` and
:func:`baselines.stats.wilson_ci` for every single-filter view of a track), looked up by the
view's key, and shown as "—" for a combination of two or more filters.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines import stats
from baselines.report.params import ReportParams
from baselines.stats.runs import scenario_key

FACETS = ("family", "kind", "actuator", "path", "fidelity")
"""Filter dimensions besides the track, in the order of a view's key."""
COLUMNS = ("policy", "key", "scenario", "track", "family", "kind", "actuators", "path",
           "fidelity", "itae_star", "lost", "lost_at", "failed", "chatter", "chatter_budget",
           "saturation_share")
"""Columns of the embedded records (one list per record, in this order)."""
MEDIAN_STREAM = 0
"""baselines.stats.summarise's random stream of the median CI (docs/benchmark.md)."""


def facet_values(r: dict[str, Any], facet: str) -> list[str]:
    """The values of ``facet`` a record belongs to (an actuator filter: each faulted one)."""
    if facet == "actuator":
        return [f"a{a}" for a in r["actuators"]] or ["none"]
    return [str(r[facet])]


def embedded(records: Sequence[dict[str, Any]], policies: Sequence[str]) -> dict[str, Any]:
    """The records as the page's script reads them (columnar, policies by index)."""
    index = {p: i for i, p in enumerate(policies)}
    rows = []
    for r in records:
        d = {**r, "policy": index[r["policy"]], "key": scenario_key(r)}
        rows.append([d.get(c) for c in COLUMNS])
    return {"columns": list(COLUMNS), "rows": rows}


def view_key(track: str, facet: str | None = None, value: str | None = None) -> str:
    """The key of a view: ``track=recoverable`` or ``track=recoverable&kind=bias``."""
    return f"track={track}" + ("" if facet is None else f"&{facet}={value}")


def _iv(iv: stats.Interval) -> list[float | None]:
    return [iv.estimate, iv.low, iv.high]


def _arrays(recs: Sequence[dict[str, Any]], policy: str) -> dict[str, float]:
    return {scenario_key(r): r["itae_star"] for r in recs
            if r["policy"] == policy and not r["failed"]}


def view_intervals(recs: Sequence[dict[str, Any]], policies: Sequence[str], baseline: str,
                   n_resamples: int, seed: int, stream: int) -> dict[str, Any]:
    """Per policy of one view: median ITAE* [CI] and win rate vs the baseline [Wilson CI]
    (paired on the episodes both have), with ``n`` to check the page's own count."""
    out: dict[str, Any] = {}
    base = _arrays(recs, baseline)
    for p in policies:
        mine = _arrays(recs, p)
        if not mine:
            continue
        x = np.array(list(mine.values()))
        rng = np.random.default_rng([seed, zlib.crc32(p.encode()), stream])
        med = stats.median_ci(x, n_resamples=n_resamples, rng=rng)
        row: dict[str, Any] = {"n": len(x), "median": _iv(med), "win": None}
        common = sorted(set(mine) & set(base))
        if p != baseline and common:
            w, t, _ = stats.win_counts([mine[k] for k in common], [base[k] for k in common])
            row["win"] = _iv(stats.wilson_ci(w, len(common)))
        out[p] = row
    return out


def main_view(recs: Sequence[dict[str, Any]], policies: Sequence[str], baseline: str,
              params: ReportParams) -> tuple[dict[str, Any], str]:
    """The whole recoverable track as :func:`baselines.stats.summarise` reports it (the
    benchmark's leaderboard numbers), on the episodes every policy has; and a note.

    Only the two intervals the page shows are computed: the median's, with summarise's own
    random stream (``default_rng([seed, crc32(policy), 0])``, docs/benchmark.md), and the
    win rate's Wilson interval; ``tests/baselines/test_report.py`` checks both against
    summarise (which also bootstraps the mean, difference and ratio: 4x the time)."""
    rec = [r for r in recs if r["track"] == "recoverable" and not r["failed"]]
    have = [p for p in policies if any(r["policy"] == p for r in rec)]
    keys = None
    for p in have:
        k = {scenario_key(r) for r in rec if r["policy"] == p}
        keys = k if keys is None else keys & k
    keys = keys or set()
    dropped = len({scenario_key(r) for r in rec}) - len(keys)
    out: dict[str, Any] = {}
    if keys and baseline in have:
        by = {p: {scenario_key(r): r["itae_star"] for r in rec if r["policy"] == p
                  and scenario_key(r) in keys} for p in have}
        order = sorted(keys)
        b = [by[baseline][k] for k in order]
        for p in have:
            x = np.array([by[p][k] for k in order])
            rng = np.random.default_rng([params.seed, zlib.crc32(p.encode()), MEDIAN_STREAM])
            row: dict[str, Any] = {"n": len(x), "win": None, "median": _iv(
                stats.median_ci(x, n_resamples=params.n_resamples, rng=rng))}
            if p != baseline:
                w, _, _ = stats.win_counts(x, b)
                row["win"] = _iv(stats.wilson_ci(w, len(x)))
            out[p] = row
    note = (f"{len(keys)} recoverable episodes every policy has"
            + (f" ({dropped} held by only some policies are left out of the intervals)"
               if dropped else ""))
    return out, note


def intervals(records: Sequence[dict[str, Any]], policies: Sequence[str], baseline: str,
              params: ReportParams) -> tuple[dict[str, Any], str]:
    """Every view's intervals by key (see the module docstring), and the main view's note."""
    views: dict[str, Any] = {}
    main, note = main_view(records, policies, baseline, params)
    stream = 100  # 0..3 are baselines.stats' own streams
    for track in sorted({r["track"] for r in records}):
        recs = [r for r in records if r["track"] == track]
        if track == "recoverable" and main:
            views[view_key(track)] = main
        else:
            views[view_key(track)] = view_intervals(recs, policies, baseline,
                                                    params.n_resamples, params.seed, stream)
        stream += 1
        for facet in FACETS:
            values = sorted({v for r in recs for v in facet_values(r, facet)})
            if facet == "fidelity" and len(values) < 2:
                continue
            for v in values:
                sub = [r for r in recs if v in facet_values(r, facet)]
                views[view_key(track, facet, v)] = view_intervals(
                    sub, policies, baseline, params.facet_resamples, params.seed, stream)
                stream += 1
    return views, note


def filter_options(records: Sequence[dict[str, Any]]) -> dict[str, list[str]]:
    """Each filter's values, as the page's selects list them."""
    opts = {"track": sorted({r["track"] for r in records})}
    for facet in FACETS:
        opts[facet] = sorted({v for r in records for v in facet_values(r, facet)})
    return opts


__all__ = ["COLUMNS", "FACETS", "embedded", "facet_values", "filter_options", "intervals",
           "view_key"]
