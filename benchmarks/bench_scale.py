"""Scale-out on one machine: the benchmark suite through local / process / ray, and a
two-seed RL sweep sequential vs ray, ratios measured in the same run.

    python benchmarks/bench_scale.py [--quick] [--workers 2] [--timesteps 70000] [--no-rl]
    RAY_ADDRESS=127.0.0.1:6379 python benchmarks/bench_scale.py --quick   # a running cluster

Suite: every registered controller on the benchmark's scored episodes (the whole test
split, or ``--quick``'s subset), in the chunks of :mod:`baselines.engine.chunks`, through
each executor; "start" is the executor's own start (a pool or Ray with its workers warmed),
"run" the map.  Targets: ray's run within 15 % of local's on the full suite.
Per-task overhead: the driver's round trip minus the worker's compute, on the suite's
tasks and on 200 no-op tasks.  RL: ``train.py``'s recipe for two seeds, one after the
other in this process vs one per Ray actor (target >= 1.7x on 2 cores); the two ways'
weights are compared.  Every row checks that its records equal local's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages

from baselines.engine.chunks import comparable, run_chunked
from baselines.engine.executors import make_executor
from baselines.rl import sweep
from baselines.suites.benchmark import load_suite, scored_episodes
from controllers import registry

QUICK_RL = ["--timesteps", "256", "--n-envs", "1", "--eval-freq", "100000",
            "--eval-scenarios", "1", "--no-initial-eval", "--env-kwargs",
            "trajectory={motion_time: 0.3, dwell_start: 0.05, dwell_end: 0.05}"]
"""The CI-sized training run (as .ci/run's console-script check)."""


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh
                       if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}"


def load() -> str:
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


def suite_rows(episodes: list, names: list[str], workers: int) -> list:
    """Table rows: local, process, ray."""
    rows = []
    t0 = time.perf_counter()
    ref = run_chunked(episodes, names, make_executor("local"), desc=None)
    t_local = time.perf_counter() - t0
    rows.append(("local", 0.0, t_local, 1.0, True, None))
    for name in ("process", "ray"):
        t0 = time.perf_counter()
        ex = make_executor(name, workers=workers)
        t1 = time.perf_counter()
        got = run_chunked(episodes, names, ex, desc=None)
        t2 = time.perf_counter()
        per_task = ex.stats.overhead_per_task_s
        noop = ex.map(abs, range(200))
        assert noop == list(range(200))
        rows.append((name, t1 - t0, t2 - t1, (t2 - t1) / t_local,
                     comparable(got) == comparable(ref),
                     (per_task, ex.stats.overhead_per_task_s)))
        ex.close()
    return rows


def rl_rows(rl_args: list[str], workers: int) -> list:
    """Two seeds sequential (local, in this process) vs one per Ray actor (its start, the
    torch/SB3 import and env warm-up, timed apart); weights compared."""
    from baselines.rl.train import main as train_main

    sweep.warm()  # this process too: the sequential clock starts warm, as the actors' do
    t0 = time.perf_counter()
    ray_ex = make_executor("ray", workers=workers, warmup=sweep.WARMUP)
    out: list = [time.perf_counter() - t0]
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp, ray_ex:
        dirs = {}
        for name, ex in (("sequential", make_executor("local")), ("ray", ray_ex)):
            d = Path(tmp) / name
            ns, rest = sweep.split_argv(["--seeds", "0", "1", "--executor",
                                         "local" if name == "sequential" else "ray",
                                         *rl_args, "--out", str(d)])
            tasks = sweep.seed_tasks(ns, rest)
            t0 = time.perf_counter()
            res = ex.map(sweep.SeedRun(train_main), tasks)
            wall = time.perf_counter() - t0
            if any(r["rc"] != 0 for r in res):
                raise RuntimeError(f"{name} sweep failed: {res}")
            dirs[name] = d
            cpu = [json.loads((d / f"s{r['seed']}" / "run.json").read_text())["segments"][-1]
                   ["cpu_s"] for r in res]
            out.append((name, wall, [r["wall_s"] for r in res], cpu))
        same = all(sweep.same_weights(dirs["sequential"] / s, dirs["ray"] / s)
                   for s in ("s0", "s1"))
    return out + [same]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the --quick suite, a 256-step sweep")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timesteps", type=int, default=70000,
                    help="per seed (full mode): 10 PPO updates of the recipe")
    ap.add_argument("--no-rl", action="store_true", help="skip the RL sweep")
    ap.add_argument("--no-suite", action="store_true", help="skip the suite (RL sweep only)")
    args = ap.parse_args(argv)
    names = list(registry.names())
    episodes = scored_episodes(load_suite(check=False), args.quick)
    print(f"machine: {machine()}; load before {load()}")
    print(f"suite: {len(episodes)} episodes x {len(names)} controllers "
          f"({'--quick subset' if args.quick else 'the whole test split'}), "
          f"{args.workers} workers")
    rows = [] if args.no_suite else suite_rows(episodes, names, args.workers)
    if rows:
        print("| executor | start [s] | run [s] | run / local | records = local | overhead "
              "per task: suite / no-op [ms] |")
        print("|---|---:|---:|---:|---|---:|")
    for name, start, run, ratio, same, ov in rows:
        ovs = "—" if ov is None else f"{ov[0] * 1e3:.1f} / {ov[1] * 1e3:.2f}"
        print(f"| {name} | {start:.1f} | {run:.1f} | {ratio:.3f} | {'yes' if same else 'NO'} "
              f"| {ovs} |")
    ok = all(r[4] for r in rows)
    if not args.no_rl:
        rl_args = QUICK_RL if args.quick else [
            "--timesteps", str(args.timesteps), "--eval-freq", "1000000", "--no-initial-eval"]
        start, seq, ray, same = rl_rows(rl_args, args.workers)
        t_seq, t_ray = seq[1], ray[1]
        print(f"RL sweep, 2 seeds, train.py {' '.join(rl_args)}:")
        print("| way | wall [s] | per run: wall of the run / CPU of its learn() [s] | cores "
              "the runs got (learn CPU / wall) |")
        print("|---|---:|---|---:|")
        for label, (_, wall, runs, cpu) in (
                ("sequential (this process)", seq),
                (f"ray (one actor per seed; start {start:.1f} s apart)", ray)):
            pairs = ", ".join(f"{w:.1f} / {c:.1f}" for w, c in zip(runs, cpu, strict=True))
            print(f"| {label} | {wall:.1f} | {pairs} | {sum(cpu) / wall:.2f} |")
        print(f"speed-up sequential / ray: {t_seq / t_ray:.2f}x; weights identical: "
              f"{'yes' if same else 'NO'}")
        ok = ok and same
    print(f"load after {load()}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
