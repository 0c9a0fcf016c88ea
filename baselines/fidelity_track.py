"""The robustness track: every registered controller on suite v1's test split at each
fidelity level of the plant (docs/fidelity.md), paired against itself on the ideal plant.

    python -m baselines.fidelity_track [--quick] [--levels ideal industrial worn]
                                       [--path paper] [--out results/fidelity]
                                       [--policies anfitsm runs/ppo_anfitsm_s0 ...]
                                       [--baseline ANFITSM-TDE]

The controllers keep their nominal rigid model and their registered gains (tuned on the
ideal plant); only the plant changes (``evaluate(..., fidelity=level)``: the evaluation
engine, every record carrying its ``fidelity``).  Per controller and level, on the
recoverable track: the median ITAE* (percentile bootstrap 95 % CI,
:func:`baselines.stats.median_ci`), the lost count, and the
degradation ratio median ITAE*(level) / median ITAE*(ideal) over the same episodes with a
paired bootstrap CI (:func:`baselines.stats.paired_median_ratio_ci`).  ``--quick`` scores the
benchmark's quick subset (:func:`baselines.suites.benchmark.scored_episodes`) with 999 resamples.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.benchmark.robustness import TRACK, json_row, markdown, summarise_levels
from baselines.benchmark.run import N_RESAMPLES
from baselines.engine import EpisodeRecord, evaluate
from baselines.suites.benchmark import PATHS, SuiteEpisode, load_suite, scored_episodes
from controllers import registry
from schonflies_env.sim.fidelity import LEVEL_NAMES


def run_levels(episodes: Sequence[SuiteEpisode], policies: Sequence[Any],
               levels: Sequence[str], progress: bool = True,
               executor: Any = None) -> list[EpisodeRecord]:
    """The engine's records of every policy on ``episodes`` at each level (the record's
    ``fidelity`` says which)."""
    out: list[EpisodeRecord] = []
    for lv in levels:
        out += evaluate(episodes, policies, executor=executor, progress=progress, fidelity=lv)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the benchmark's quick subset")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--path", choices=sorted(PATHS), default=None,
                    help="only the test episodes of this reference path")
    ap.add_argument("--out", type=Path, default=None, help="also write fidelity.md/.json here")
    ap.add_argument("--policies", nargs="+", default=None, metavar="POLICY",
                    help="policies (registered names, package.module:Object, SB3 .zip files "
                         "or train.py run directories; default: every registered controller)")
    ap.add_argument("--baseline", default=None, metavar="LABEL",
                    help="also pair every policy against this one at each level (its label, "
                         "e.g. 'ANFITSM-TDE')")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    levels = list(dict.fromkeys(["ideal", *args.levels]))  # the ratio's reference first
    t0 = time.perf_counter()
    suite = load_suite(check=not args.quick)
    eps = [e for e in scored_episodes(suite, args.quick) if e.track == TRACK
           and (args.path is None or e.path == args.path)]
    policies = args.policies or list(registry.names())
    records = run_levels(eps, policies, levels, progress=not args.no_progress)
    labels = set(r.policy for r in records)
    if args.baseline is not None and args.baseline not in labels:
        ap.error(f"--baseline {args.baseline!r} is not a policy of this run "
                 f"({', '.join(sorted(labels))})")
    rows = summarise_levels(records, levels, N_RESAMPLES[args.quick], args.baseline)
    md = markdown(rows, args.baseline)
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
             "policies": policies, "baseline": args.baseline,
             "rows": [json_row(r) for r in rows]}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
