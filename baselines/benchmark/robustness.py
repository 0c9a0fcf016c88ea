"""The robustness track's scoring: records at several plant fidelity levels -> per policy
and level, the median ITAE* with CI and the paired degradation ratio to the ideal plant."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines import stats
from baselines.engine import EpisodeRecord, scored

TRACK = "recoverable"
"""chosen: the main leaderboard's track (ITAE* is comparable across levels there)."""


def summarise_levels(records: Sequence[EpisodeRecord], levels: Sequence[str],
                     n_resamples: int) -> list[dict[str, Any]]:
    """One row per (policy, level) on the recoverable track: median ITAE* with CI, lost
    count, and the paired degradation ratio median ITAE*(level) / median ITAE*(ideal) over
    the same episodes (None for ideal itself, or without an ideal run)."""
    by: dict[tuple[str, str], dict[str, EpisodeRecord]] = {}
    for r in scored(records):
        if r.track == TRACK:
            by.setdefault((r.policy, r.fidelity), {})[r.scenario] = r
    rows = []
    for pol in dict.fromkeys(r.policy for r in records):
        base = by.get((pol, "ideal"))
        for lv in levels:
            cur = by.get((pol, lv))
            if not cur:
                continue
            ids = sorted(cur) if base is None else sorted(set(cur) & set(base))
            x = np.array([cur[k].itae_star for k in ids])
            ratio = None
            if base is not None and lv != "ideal":
                ratio = stats.paired_median_ratio_ci(
                    x, np.array([base[k].itae_star for k in ids]), n_resamples=n_resamples)
            rows.append({"policy": pol, "level": lv, "episodes": len(ids),
                         "lost": sum(cur[k].lost for k in ids),
                         "median_itae_star": stats.median_ci(x, n_resamples=n_resamples),
                         "degradation": ratio})
    return rows


def _iv(iv: stats.Interval | None) -> str:
    if iv is None or iv.estimate is None:
        return "—"
    f = stats.format_number
    return f"{f(iv.estimate)} [{f(iv.low)}, {f(iv.high)}]"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| policy | level | episodes | lost | median ITAE* [95 % CI] | "
             "degradation: median ratio to ideal [95 % CI, paired] |",
             "|---|---|---:|---:|---|---|"]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['level']} | {r['episodes']} | {r['lost']} | "
                     f"{_iv(r['median_itae_star'])} | {_iv(r['degradation'])} |")
    return "\n".join(lines)


def json_row(r: dict[str, Any]) -> dict[str, Any]:
    def iv(x: stats.Interval | None) -> Any:
        return None if x is None else {"estimate": x.estimate, "low": x.low, "high": x.high}
    return {**r, "median_itae_star": iv(r["median_itae_star"]),
            "degradation": iv(r["degradation"])}




__all__ = ["TRACK", "json_row", "markdown", "summarise_levels"]
