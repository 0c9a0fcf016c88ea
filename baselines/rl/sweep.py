"""Seed sweeps of train.py: one training run per seed, one task each, on an executor.

    python train.py --seeds 0 8 16 --executor ray --base ctc --out runs/ppo_ctc
    RAY_ADDRESS=10.0.0.5:6379 python train.py --seeds 0 8 16 --executor ray ...

Every other flag is train.py's own and applies to every seed; seed s trains into
``OUT/s{s}`` (with ``--out OUT``) or train.py's default ``runs/{algo}_{base}_s{s}``,
relative to the directory the sweep was started in.  A task is the training command's
argument list (data: no model, no environment travels), run by :func:`train.py's main
<baselines.rl.train.main>` in the worker with one torch thread (train.py's default
``--threads 1``; the worker's OMP/MKL/numba threads are pinned to 1 as well), so two
workers on two cores train two seeds side by side.  ``local`` trains the seeds one after
the other in this process.  A seed's run is the same whichever executor trains it
(.ci/run compares the weights); on a multi-node cluster the output directory must be on
a filesystem every node sees (docs/scale-out.md).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from baselines.engine import executors

WARMUP = "baselines.rl.sweep:warm"
"""Run once per worker (process or Ray actor) of a sweep."""


def add_arguments(ap: Any) -> None:
    """The sweep's flags (train.py's --help lists them)."""
    g = ap.add_argument_group("seed sweep (baselines/rl/sweep.py)")
    g.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                   help="train one run per seed (replaces --seed), OUT/s{seed} each")
    executors.add_arguments(g)


def split_argv(argv: Sequence[str]) -> tuple[argparse.Namespace, list[str]]:
    """(the sweep's flags, the rest: train.py's own flags)."""
    ap = argparse.ArgumentParser(add_help=False, allow_abbrev=False)  # --seed != --seeds
    add_arguments(ap)
    ns, rest = ap.parse_known_args(list(argv))
    return ns, rest


def requested(argv: Sequence[str] | None) -> bool:
    """Whether the command line asks for a sweep (``--seeds``)."""
    args = sys.argv[1:] if argv is None else argv
    if "-h" in args or "--help" in args:
        return False
    ns = split_argv(args)[0]
    return ns.seeds is not None or ns.executor != "local" or ns.ray_address is not None \
        or ns.workers is not None  # (without --seeds: refused by main)


def warm() -> None:
    """A sweep worker's warm-up, once: import torch and SB3 (seconds) and load the
    environment's kernels from numba's cache (one step), before the first seed's clock."""
    import gymnasium as gym
    import stable_baselines3  # noqa: F401
    import torch  # noqa: F401

    from schonflies_env import ENV_ID

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


class SeedRun:
    """The task of one seed: ``train_main(argv)`` in ``cwd``; returns its summary."""

    def __init__(self, train_main: Callable[[list[str]], int]) -> None:
        self.train_main = train_main

    def __call__(self, task: dict[str, Any]) -> dict[str, Any]:
        os.chdir(task["cwd"])
        t0 = time.perf_counter()
        rc = self.train_main(list(task["argv"]))
        return {"seed": task["seed"], "rc": int(rc), "out": task["out"],
                "wall_s": round(time.perf_counter() - t0, 2), "host": platform.node(),
                "pid": os.getpid()}


def _option(rest: Sequence[str], flag: str) -> str | None:
    """The value of the last ``flag VALUE`` / ``flag=VALUE`` in ``rest``."""
    val = None
    for i, tok in enumerate(rest):
        if tok == flag and i + 1 < len(rest):
            val = rest[i + 1]
        elif tok.startswith(flag + "="):
            val = tok.split("=", 1)[1]
    return val


def seed_tasks(ns: argparse.Namespace, rest: list[str]) -> list[dict[str, Any]]:
    """One task per seed: train.py's arguments with that seed and its run directory."""
    if ns.seeds is None:
        raise ValueError("--executor, --ray-address and --workers are for a seed sweep: "
                         "give --seeds")
    seeds = list(ns.seeds)
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds must be distinct integers >= 0, got {seeds}")
    if any(t == "--seed" or t.startswith("--seed=") for t in rest):
        raise ValueError("--seeds replaces --seed: give one of them")
    out = _option(rest, "--out")
    tasks = []
    for s in seeds:
        argv = [*rest, "--seed", str(s)]
        if out is not None:
            argv += ["--out", str(Path(out) / f"s{s}")]
        if ns.executor != "local":
            argv.append("--no-progress")  # bars of parallel runs would interleave
        tasks.append({"seed": s, "argv": argv, "cwd": os.getcwd(),
                      "out": None if out is None else str(Path(out) / f"s{s}")})
    return tasks


def main(argv: Sequence[str] | None, train_main: Callable[[list[str]], int]) -> int:
    """Run the sweep; the exit code is 0 if every seed's run returned 0."""
    ns, rest = split_argv(sys.argv[1:] if argv is None else argv)
    try:
        tasks = seed_tasks(ns, rest)
        ex = executors.make_executor(ns.executor, ns.ray_address, ns.workers,
                                     warmup=None if ns.executor == "local" else WARMUP)
    except (ValueError, ConnectionError) as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    with ex:
        done = ex.map(SeedRun(train_main), tasks, desc=f"seeds ({ns.executor})")
    wall = time.perf_counter() - t0
    for r in done:
        print(f"seed {r['seed']}: exit {r['rc']}, {r['wall_s']:.1f} s on {r['host']} "
              f"(pid {r['pid']})" + (f" -> {r['out']}" if r["out"] else ""))
    serial = sum(r["wall_s"] for r in done)
    print(f"{len(done)} seeds via {ns.executor} in {wall:.1f} s (sum of runs {serial:.1f} s, "
          f"{serial / max(wall, 1e-9):.2f}x)")
    return next((r["rc"] for r in done if r["rc"] != 0), 0)





def same_weights(a: Path, b: Path) -> bool:
    """Whether two runs' final policies (``model.zip``'s ``policy.pth``) are equal, tensor
    for tensor."""
    import io
    import zipfile

    import torch as th

    def load(p: Path) -> dict[str, Any]:
        with zipfile.ZipFile(p / "model.zip") as z:
            return th.load(io.BytesIO(z.read("policy.pth")), weights_only=True)

    sa, sb = load(a), load(b)
    return sa.keys() == sb.keys() and all(th.equal(sa[k], sb[k]) for k in sa)


def compare_main(argv: Sequence[str] | None = None) -> int:
    """``python -m baselines.rl.sweep A B``: exit 0 if every seed directory ``s*`` of sweep
    A trained the same weights as B's (and different seeds different weights)."""
    ap = argparse.ArgumentParser(description=compare_main.__doc__)
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    runs = sorted(p.name for p in args.a.glob("s*") if (p / "model.zip").is_file())
    if not runs or runs != sorted(p.name for p in args.b.glob("s*")
                                  if (p / "model.zip").is_file()):
        print(f"{args.a} and {args.b} hold different seed runs", file=sys.stderr)
        return 1
    same = {r: same_weights(args.a / r, args.b / r) for r in runs}
    distinct = len(runs) < 2 or not same_weights(args.a / runs[0], args.a / runs[1])
    for r, ok in same.items():
        print(f"{r}: {'identical' if ok else 'DIFFERENT'} weights")
    if not distinct:
        print(f"{runs[0]} and {runs[1]} trained the same weights: seeds not applied",
              file=sys.stderr)
    return 0 if all(same.values()) and distinct else 1


__all__ = ["WARMUP", "SeedRun", "add_arguments", "compare_main", "main", "requested",
           "same_weights", "seed_tasks", "split_argv", "warm"]

if __name__ == "__main__":
    raise SystemExit(compare_main())
