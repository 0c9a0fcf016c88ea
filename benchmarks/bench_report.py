"""Wall time of the web report's build (``baselines.report.build_report``).

    python benchmarks/bench_report.py           # full-suite-sized records, target <= 30 s
    python benchmarks/bench_report.py --quick   # CI: a small folder

The records are **synthesised** (no full engine run is needed): every registered controller
runs on every 8th test episode of suite v1 plus the three Eq. 44 episodes
(``tests/report_records.py``: the benchmark's compiled runner, real records), and
``resample_full`` grows that to 927 episodes x 9 policies by copying real episodes (their
ITAE* scaled down a little, so each policy's worst episode is a real one and the default
episode pages re-simulate real suite episodes) and cloning a policy.  The FDI part is the
quick benchmark's real ``fdi.json``.  Printed: the whole build (every page, the default
episode pages: each policy on the paper episode and on its worst recoverable one), the
build without the episode pages, and their difference per episode page.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# this checkout first, then the tests' fixtures: tests/ alone would shadow the packages
# `controllers` and `baselines` with its test folders of the same names (namespace packages)
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from report_records import pick_episodes, resample_full, write_results  # noqa: E402


def source_episodes(quick: bool) -> list:
    """The real episodes the synthetic records are resampled from."""
    from baselines.suites.benchmark import load_suite

    if quick:
        return pick_episodes()
    test = load_suite(check=False).select(split="test")
    return list(dict.fromkeys(test[::8] + [e for e in test if e.family == "paper"]))


def timed(fn, *args, **kw) -> tuple[tuple[float, float], object]:
    """((wall s, CPU s of this process), result): on a shared machine the CPU time is what
    the build costs an idle core."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args, **kw)
    return (time.perf_counter() - t0, time.process_time() - c0), out


class PoolMap:
    """The evaluation engine's Executor shape (``map(fn, items, desc=None)``) over a spawn
    process pool, for ``--workers`` (until baselines.engine.executors lands)."""

    def __init__(self, workers: int) -> None:
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        self.pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"))

    def map(self, fn, items, desc=None) -> list:
        return list(self.pool.map(fn, items))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--workers", type=int, default=0,
                    help="also time the episode pages on this many worker processes")
    args = ap.parse_args()
    from baselines.report import build_report
    from controllers import registry

    names = ("anfitsm", "ctc", "smc") if args.quick else tuple(registry.names())
    size = (120, 4) if args.quick else (927, 9)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        t_src, _ = timed(write_results, d / "real", names, agent=False, python=False,
                         episodes=source_episodes(args.quick))
        resample_full(d / "real", d / "full", *size)
        n_rec = sum(1 for _ in (d / "full" / "records.jsonl").open())
        build_report(d / "full", d / "warm", episode_pages_on=False, progress=False)  # imports
        t_all, index = timed(build_report, d / "full", d / "report", progress=False)
        t_no, _ = timed(build_report, d / "full", d / "report_no_ep", episode_pages_on=False,
                        progress=False)
        n_pages = len(list((index.parent / "episodes").glob("*.html")))
        t_pool = None
        if args.workers:
            pool = PoolMap(args.workers)
            t_pool, _ = timed(build_report, d / "full", d / "report_pool", progress=False,
                              executor=pool)
            pool.pool.shutdown()
    print(f"source: {len(names)} controllers on {len(source_episodes(args.quick))} real "
          f"episodes ({t_src[0]:.1f} s); synthesised {n_rec} records = {size[0]} episodes x "
          f"{size[1]} policies; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} "
          "cores")
    print("| build | wall [s] | CPU [s] |\n|---|---:|---:|")
    print(f"| whole report ({n_pages} episode pages; target <= 30 s) | {t_all[0]:.1f} | "
          f"{t_all[1]:.1f} |")
    print(f"| without episode pages | {t_no[0]:.1f} | {t_no[1]:.1f} |")
    if t_pool is not None:
        print(f"| whole report, episode pages on {args.workers} worker processes | "
              f"{t_pool[0]:.1f} | {t_pool[1]:.1f} (this process) |")
    if n_pages:
        print(f"| per episode page (difference) | {(t_all[0] - t_no[0]) / n_pages:.2f} | "
              f"{(t_all[1] - t_no[1]) / n_pages:.2f} |")


if __name__ == "__main__":
    main()
