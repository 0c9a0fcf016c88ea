"""The robustness track: every registered controller on suite v1's test split at each
fidelity level of the plant (docs/fidelity.md), paired against itself on the ideal plant.

    python -m baselines.fidelity_track [--quick] [--levels ideal industrial worn]
                                       [--out results/fidelity]

The controllers keep their nominal rigid model and their registered gains (tuned on the
ideal plant); only the plant changes (``evaluate(..., fidelity=level)``: the evaluation
engine, every record carrying its ``fidelity``).  Per controller and level, on the
recoverable track: the median ITAE* (percentile bootstrap 95 % CI,
:func:`baselines.stats.median_ci`), the lost count, and the
degradation ratio median ITAE*(level) / median ITAE*(ideal) over the same episodes with a
paired bootstrap CI (:func:`baselines.stats.paired_median_ratio_ci`).  ``--quick`` scores the
benchmark's quick subset (:func:`baselines.benchmark.run.scored_episodes`) with 999 resamples.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.benchmark.run import N_RESAMPLES, scored_episodes
from baselines.benchmark.suite import SuiteEpisode, load_suite
from baselines.engine import EpisodeRecord, evaluate, scored
from controllers import registry
from schonflies_env.sim.fidelity import LEVEL_NAMES

TRACK = "recoverable"
"""chosen: the main leaderboard's track (ITAE* is comparable across levels there)."""


def run_levels(episodes: Sequence[SuiteEpisode], policies: Sequence[Any],
               levels: Sequence[str], progress: bool = True,
               executor: Any = None) -> list[EpisodeRecord]:
    """The engine's records of every policy on ``episodes`` at each level (the record's
    ``fidelity`` says which)."""
    out: list[EpisodeRecord] = []
    for lv in levels:
        out += evaluate(episodes, policies, executor=executor, progress=progress, fidelity=lv)
    return out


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


def _json_row(r: dict[str, Any]) -> dict[str, Any]:
    def iv(x: stats.Interval | None) -> Any:
        return None if x is None else {"estimate": x.estimate, "low": x.low, "high": x.high}
    return {**r, "median_itae_star": iv(r["median_itae_star"]),
            "degradation": iv(r["degradation"])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the benchmark's quick subset")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--out", type=Path, default=None, help="also write fidelity.md/.json here")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    levels = list(dict.fromkeys(["ideal", *args.levels]))  # the ratio's reference first
    t0 = time.perf_counter()
    suite = load_suite(check=not args.quick)
    eps = [e for e in scored_episodes(suite, args.quick) if e.track == TRACK]
    records = run_levels(eps, list(registry.names()), levels, progress=not args.no_progress)
    rows = summarise_levels(records, levels, N_RESAMPLES[args.quick])
    md = markdown(rows)
    head = (f"Robustness track: suite v1 test split, {TRACK} track, {len(eps)} episodes"
            f"{' (--quick subset)' if args.quick else ''}, levels {', '.join(levels)}; "
            f"{time.perf_counter() - t0:.0f} s\n")
    print(head)
    print(md)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "fidelity.md").write_text(head + "\n" + md + "\n")
        (args.out / "fidelity.json").write_text(json.dumps(
            {"track": TRACK, "quick": args.quick, "levels": levels,
             "rows": [_json_row(r) for r in rows]}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
