"""The benchmark's scored episodes x controllers through an executor, as JSONL records.

    records = run_chunked(episodes, ["anfitsm", "ctc"], executor)

    python -m baselines.engine.chunks --executor ray --quick --out records.jsonl
    python -m baselines.engine.chunks --executor local --quick --out a.jsonl --compare b.jsonl

The work is cut and run by the evaluation engine (:func:`baselines.engine.evaluate`: its
chunks of one policy on at most ``CHUNK`` episodes of one path and track, as data for the
executors that pickle: registered controller names and the suite-episode dicts as stored in
``suite_v1.json``, each with its scenario and noise seed), so this command and the benchmark
run the same tasks.  Chunking is a function of the episode list and the controllers alone,
never of the executor or the number of workers, so every executor returns the same records,
bit for bit (``wall_time`` aside: a measurement).  This module adds the command, the JSONL
files and their comparison.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from baselines.engine.evaluate import evaluate
from baselines.engine.executors import Executor, add_arguments, make_executor

NONDETERMINISTIC = ("wall_time",)
"""Record fields that are measurements, not results (left out of equality checks)."""


def run_chunked(episodes: Iterable[Any], controllers: Sequence[str], executor: Executor,
                desc: str | None = "episodes") -> list[dict[str, Any]]:
    """Every controller on every episode through ``executor`` (the evaluation engine's
    chunks): one record dict per (controller, episode), controllers outer, each
    controller's episodes grouped by path and track (in order of first appearance)."""
    if not controllers:
        raise ValueError("run_chunked needs at least one controller")
    recs = evaluate(list(episodes), list(controllers), executor, progress=desc is not None)
    return [r.to_dict() for r in recs]


def comparable(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records without their measured fields (:data:`NONDETERMINISTIC`)."""
    return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC} for r in records]


def write_jsonl(path: Path, records: Iterable[dict[str, Any]]) -> Path:
    """One JSON object per line (repr-exact floats: ``json`` round-trips them)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in records))
    return path


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def main(argv: list[str] | None = None) -> int:
    """The benchmark's scored episodes × controllers through an executor, as JSONL records;
    ``--compare``: exit 1 unless they equal another run's (``wall_time`` aside)."""
    from baselines.suites.benchmark import load_suite, scored_episodes
    from controllers import registry

    ap = argparse.ArgumentParser(description=main.__doc__)
    add_arguments(ap)
    ap.add_argument("--quick", action="store_true", help="the benchmark's --quick subset")
    ap.add_argument("--controllers", nargs="+", default=None)
    ap.add_argument("--out", type=Path, required=True, help="records.jsonl to write")
    ap.add_argument("--compare", type=Path, default=None, help="records.jsonl to equal")
    args = ap.parse_args(argv)
    names = args.controllers or list(registry.names())
    episodes = scored_episodes(load_suite(check=False), args.quick)
    t0 = time.perf_counter()
    with make_executor(args.executor, args.ray_address, args.workers) as ex:
        t1 = time.perf_counter()
        recs = run_chunked(episodes, names, ex, desc=f"{args.executor} chunks")
    t2 = time.perf_counter()
    write_jsonl(args.out, recs)
    print(f"{len(recs)} records ({len(episodes)} episodes x {len(names)} controllers) via "
          f"{args.executor}: start {t1 - t0:.1f} s, run {t2 - t1:.1f} s -> {args.out}")
    if args.compare is not None:
        ref = read_jsonl(args.compare)
        if comparable(ref) != comparable(read_jsonl(args.out)):
            print(f"records differ from {args.compare}", file=sys.stderr)
            return 1
        print(f"identical to {args.compare} ({len(ref)} records, wall_time aside)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["NONDETERMINISTIC", "comparable", "main", "read_jsonl", "run_chunked",
           "write_jsonl"]
