"""Suite episodes × controllers cut into tasks of a few seconds, and the task itself.

    payloads = make_chunks(episodes, ["anfitsm", "ctc"], seed=0)
    records = [r for rs in executor.map(run_chunk, payloads) for r in rs]

    python -m baselines.engine.chunks --executor ray --quick --out records.jsonl
    python -m baselines.engine.chunks --executor local --quick --out a.jsonl --compare b.jsonl

A payload is data only: suite-episode dicts as stored in ``suite_v1.json`` (each with its
scenario and the scenario's noise seed), registered controller names, and a seed of its own
(``SeedSequence(run seed).spawn``, one child per chunk, for whatever in a task is random).
Chunking is a function of the episode list, the controllers and :data:`CHUNK_RUNS` alone,
never of the executor or the number of workers, so every executor runs the same tasks and
returns the same records, bit for bit (``wall_time`` aside: a measurement).

:func:`run_chunk` is the seam the evaluation engine fills: it takes a payload and
returns one record dict per (controller, episode); today it runs
:func:`baselines.engine.runner.run_suite` per path.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.engine.executors import Executor, add_arguments, make_executor

CHUNK_RUNS = 64
"""chosen: episode runs (controllers × episodes) per task: ~3 s of one core on the 2-core
reference machine (a suite run is 25-60 ms), so the executor's overhead (measured: a few
ms per task, benchmarks/bench_scale.py) stays below 1 % and the full test split (465
episodes × 8 controllers) gives ~60 tasks to balance over the workers."""
NONDETERMINISTIC = ("wall_time",)
"""Record fields that are measurements, not results (left out of equality checks)."""


def episode_dicts(episodes: Iterable[Any]) -> list[dict[str, Any]]:
    """Suite episodes (``SuiteEpisode`` or their dicts) as the dicts of the suite file."""
    return [e if isinstance(e, dict) else e.to_dict() for e in episodes]


def make_chunks(episodes: Iterable[Any], controllers: Sequence[str], seed: int = 0,
                chunk_runs: int = CHUNK_RUNS) -> list[dict[str, Any]]:
    """The payloads of a run: per path (in order of first appearance), consecutive slices
    of ``max(1, chunk_runs // len(controllers))`` episodes, every controller on each.

    :raises ValueError: no controller, or ``chunk_runs`` < 1.
    """
    if not controllers:
        raise ValueError("make_chunks needs at least one controller")
    if chunk_runs < 1:
        raise ValueError(f"chunk_runs must be >= 1, got {chunk_runs}")
    by_path: dict[str, list[dict[str, Any]]] = {}
    for e in episode_dicts(episodes):
        by_path.setdefault(e["path"], []).append(e)
    size = max(1, chunk_runs // len(controllers))
    parts = [eps[lo:lo + size] for eps in by_path.values() for lo in range(0, len(eps), size)]
    children = np.random.SeedSequence(seed).spawn(len(parts))
    return [{"episodes": part, "controllers": list(controllers), "chunk": k,
             "seed": {"entropy": int(ss.entropy), "spawn_key": [int(x) for x in ss.spawn_key]}}
            for k, (part, ss) in enumerate(zip(parts, children, strict=True))]


def chunk_rng(payload: dict[str, Any]) -> np.random.Generator:
    """The generator of a chunk's own randomness (from its payload, never the worker)."""
    s = payload["seed"]
    return np.random.default_rng(np.random.SeedSequence(s["entropy"],
                                                        spawn_key=tuple(s["spawn_key"])))


def run_chunk(payload: dict[str, Any]) -> list[dict[str, Any]]:
    """Every controller of the payload on every episode of it, through the evaluation
    engine (:func:`baselines.engine.evaluate.run_chunk`, one policy at a time): one record
    dict per (controller, episode), controllers outer.  The scenarios carry their noise
    seeds: nothing else is random."""
    from baselines.engine.evaluate import run_chunk as engine_chunk
    from controllers import registry

    out: list[dict[str, Any]] = []
    for n in payload["controllers"]:
        recs = engine_chunk({"policy": n, "name": registry.label(n),
                             "episodes": payload["episodes"],
                             "task": payload.get("task", True),
                             "fidelity": payload.get("fidelity")})
        out += [r.to_dict() for r in recs]
    return out


def run_chunked(episodes: Iterable[Any], controllers: Sequence[str], executor: Executor,
                seed: int = 0, chunk_runs: int = CHUNK_RUNS,
                desc: str | None = "episodes") -> list[dict[str, Any]]:
    """Every controller on every episode through ``executor``: the records of
    :func:`run_chunk`, chunk after chunk."""
    payloads = make_chunks(episodes, controllers, seed, chunk_runs)
    return [r for rs in executor.map(run_chunk, payloads, desc=desc) for r in rs]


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
    ap.add_argument("--seed", type=int, default=0, help="the run's seed (chunk seeds)")
    ap.add_argument("--chunk-runs", type=int, default=CHUNK_RUNS)
    ap.add_argument("--out", type=Path, required=True, help="records.jsonl to write")
    ap.add_argument("--compare", type=Path, default=None, help="records.jsonl to equal")
    args = ap.parse_args(argv)
    names = args.controllers or list(registry.names())
    episodes = scored_episodes(load_suite(check=False), args.quick)
    t0 = time.perf_counter()
    with make_executor(args.executor, args.ray_address, args.workers) as ex:
        t1 = time.perf_counter()
        recs = run_chunked(episodes, names, ex, args.seed, args.chunk_runs,
                           desc=f"{args.executor} chunks")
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


__all__ = ["CHUNK_RUNS", "NONDETERMINISTIC", "chunk_rng", "comparable", "episode_dicts",
           "main", "make_chunks", "read_jsonl", "run_chunk", "run_chunked", "write_jsonl"]
