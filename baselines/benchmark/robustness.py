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
                     n_resamples: int, baseline: str | None = None) -> list[dict[str, Any]]:
    """One row per (policy, level) on the recoverable track: median ITAE* with CI, lost
    count, and the paired degradation ratio median ITAE*(level) / median ITAE*(ideal) over
    the same episodes (None for ideal itself, or without an ideal run); with ``baseline``
    (a policy label) also ``vs_baseline``: median ITAE*(policy) / median ITAE*(baseline) at
    the same level over their shared episodes, paired (e.g. a residual agent against its
    base alone: the sim-to-sim gap of what the agent adds)."""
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
            row = {"policy": pol, "level": lv, "episodes": len(ids),
                   "lost": sum(cur[k].lost for k in ids),
                   "median_itae_star": stats.median_ci(x, n_resamples=n_resamples),
                   "degradation": ratio}
            ref = by.get((baseline, lv)) if baseline is not None else None
            if ref is not None and pol != baseline:
                shared = sorted(set(ids) & set(ref))
                row["vs_baseline"] = stats.paired_median_ratio_ci(
                    np.array([cur[k].itae_star for k in shared]),
                    np.array([ref[k].itae_star for k in shared]), n_resamples=n_resamples)
            rows.append(row)
    return rows


def markdown(rows: Sequence[dict[str, Any]], baseline: str | None = None) -> str:
    """The rows as a Markdown table (a ``vs <baseline>`` column when a baseline is given)."""
    vs = f" ratio to {baseline} at the level [95 % CI, paired] |" if baseline else ""
    lines = ["| policy | level | episodes | lost | median ITAE* [95 % CI] | "
             "degradation: median ratio to ideal [95 % CI, paired] |" + vs,
             "|---|---|---:|---:|---|---|" + ("---|" if baseline else "")]
    for r in rows:
        extra = f" {stats.format_interval(r.get('vs_baseline'))} |" if baseline else ""
        lines.append(f"| {r['policy']} | {r['level']} | {r['episodes']} | {r['lost']} | "
                     f"{stats.format_interval(r['median_itae_star'])} | "
                     f"{stats.format_interval(r['degradation'])} |" + extra)
    return "\n".join(lines)


def json_row(r: dict[str, Any]) -> dict[str, Any]:
    def iv(x: stats.Interval | None) -> Any:
        return None if x is None else {"estimate": x.estimate, "low": x.low, "high": x.high}
    out = {**r, "median_itae_star": iv(r["median_itae_star"]),
           "degradation": iv(r["degradation"])}
    if "vs_baseline" in r:
        out["vs_baseline"] = iv(r["vs_baseline"])
    return out




__all__ = ["TRACK", "json_row", "markdown", "summarise_levels"]
