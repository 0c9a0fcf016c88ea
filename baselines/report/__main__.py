"""``python -m baselines.report RESULTS_DIR [--out report/]``: build the static report."""

from __future__ import annotations

import argparse
import sys
import time

from baselines.report.build import build_report
from baselines.report.inputs import ReportInputError
from baselines.report.params import ReportParams


def main(argv: list[str] | None = None) -> int:
    """The command line (see :mod:`baselines.report`)."""
    ap = argparse.ArgumentParser(prog="python -m baselines.report",
                                 description="Build the benchmark's static HTML report from "
                                 "a results folder (records.jsonl, meta.json, fdi.json).")
    ap.add_argument("results", help="results folder (python -m baselines.benchmark --out DIR)")
    ap.add_argument("--out", default="report", help="output folder (default: report/)")
    ap.add_argument("--episode", action="append", default=[], metavar="POLICY:SCENARIO",
                    help="add an episode page (policy name or spec; repeatable)")
    ap.add_argument("--no-episodes", action="store_true",
                    help="skip the episode pages (no re-simulation)")
    ap.add_argument("--seed", type=int, default=ReportParams().seed,
                    help="seed of every bootstrap")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        index = build_report(args.results, args.out, extra_episodes=args.episode,
                             episode_pages_on=not args.no_episodes,
                             params=ReportParams(seed=args.seed),
                             progress=not args.no_progress)
    except (ReportInputError, ValueError) as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {index} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
