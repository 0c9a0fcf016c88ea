"""The robustness track: every registered controller on suite v1's test split at each
fidelity level of the plant (docs/fidelity.md), paired against itself on the ideal plant.

    python -m baselines.fidelity_track [--quick] [--levels ideal industrial worn]
                                       [--path paper] [--out results/fidelity]

The controllers keep their nominal rigid model and their registered gains (tuned on the
ideal plant); only the plant changes (``run_suite(..., fidelity=level)``, the suite runner's
compiled loop).  Per controller and level, on the recoverable track: the median ITAE*
(percentile bootstrap 95 % CI, :func:`baselines.stats.median_ci`), the lost count, and the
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
from baselines.benchmark.suite import PATHS, SuiteEpisode, load_suite
from baselines.runner import run_suite
from controllers import registry
from controllers.registry import make_controller
from schonflies_env.sim.fidelity import LEVEL_NAMES

TRACK = "recoverable"
"""chosen: the main leaderboard's track (ITAE* is comparable across levels there)."""


def run_levels(episodes: Sequence[SuiteEpisode], names: Sequence[str],
               levels: Sequence[str], progress: bool = True) -> dict[str, dict[str, np.ndarray]]:
    """level -> controller -> (E,) ITAE* over ``episodes`` (their order), and the lost flags
    under ``"lost"`` -> controller."""
    ctrls = {n: make_controller(n) for n in names}
    by_path: dict[str, list[int]] = {}
    for i, e in enumerate(episodes):
        by_path.setdefault(e.path, []).append(i)
    out: dict[str, dict[str, np.ndarray]] = {}
    for lv in levels:
        star = {n: np.full(len(episodes), np.nan) for n in names}
        lost = {n: np.zeros(len(episodes), dtype=bool) for n in names}
        for path, idx in by_path.items():
            res = run_suite(ctrls, [episodes[i].scenario for i in idx], trajectory=PATHS[path],
                            fidelity=lv, progress=f"{lv}/{path}" if progress else False)
            for c, n in enumerate(res.controllers):
                star[n][idx] = res.itae_star[c]
                lost[n][idx] = ~np.isnan(res.loss_time[c])
        out[lv] = star
        out[f"lost:{lv}"] = lost
    return out


def summarise_levels(runs: dict[str, dict[str, np.ndarray]], names: Sequence[str],
                     levels: Sequence[str], n_resamples: int) -> list[dict[str, Any]]:
    """One row per (controller, level): median ITAE* with CI, lost count, and the paired
    degradation ratio against the controller's own ideal run (None for ideal itself)."""
    rows = []
    for n in names:
        base = runs["ideal"][n] if "ideal" in runs else None
        for lv in levels:
            x = runs[lv][n]
            med = stats.median_ci(x, n_resamples=n_resamples)
            ratio = None
            if base is not None and lv != "ideal":
                ratio = stats.paired_median_ratio_ci(x, base, n_resamples=n_resamples)
            rows.append({"controller": n, "label": registry.label(n), "level": lv,
                         "episodes": int(len(x)), "lost": int(runs[f"lost:{lv}"][n].sum()),
                         "median_itae_star": med, "degradation": ratio})
    return rows


def _iv(iv: stats.Interval | None) -> str:
    if iv is None or iv.estimate is None:
        return "—"
    f = stats.format_number
    return f"{f(iv.estimate)} [{f(iv.low)}, {f(iv.high)}]"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| controller | level | episodes | lost | median ITAE* [95 % CI] | "
             "degradation: median ratio to ideal [95 % CI, paired] |",
             "|---|---|---:|---:|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['level']} | {r['episodes']} | {r['lost']} | "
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
    ap.add_argument("--path", choices=sorted(PATHS), default=None,
                    help="only the test episodes of this reference path")
    ap.add_argument("--out", type=Path, default=None, help="also write fidelity.md/.json here")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    levels = list(dict.fromkeys(["ideal", *args.levels]))  # the ratio's reference first
    t0 = time.perf_counter()
    suite = load_suite(check=not args.quick)
    eps = [e for e in scored_episodes(suite, args.quick) if e.track == TRACK
           and (args.path is None or e.path == args.path)]
    names = list(registry.names())
    runs = run_levels(eps, names, levels, progress=not args.no_progress)
    rows = summarise_levels(runs, names, levels, N_RESAMPLES[args.quick])
    md = markdown(rows)
    head = (f"Robustness track: suite v1 test split, {TRACK} track, {len(eps)} episodes"
            f"{' (--quick subset)' if args.quick else ''}"
            f"{f', path {args.path}' if args.path else ''}, levels {', '.join(levels)}; "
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
