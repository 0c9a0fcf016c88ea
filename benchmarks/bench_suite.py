"""Wall time of run_suite: every registered controller x 100 random scenarios x one full
episode (3.5 s, 17,500 control periods), in the compiled closed loop; then the evaluation
engine on suite v1 (every episode; --quick: every 40th): a Python PD controller (the
generic path: one ``predict`` per period for the batch) against the compiled PID law on the
same episodes (target <= 3x), and the engine's compiled path against the plain runner
(``run_suite`` without the engine's records, as before the engine; target ~1x).

    python benchmarks/bench_suite.py [--scenarios 100] [--variants] [--quick]

``--variants`` adds two tuning-grid points (ANFITSM-TDE with ρ_max = inf, CTC with
ω_n = 40) to the five registered controllers: seven controllers.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages

from baselines.engine import evaluate
from baselines.engine.runner import run_suite
from baselines.suites.benchmark import PATHS, load_suite
from controllers.base import Controller
from controllers.registry import make_controller, names
from schonflies_env.sim.scenario import random_scenario
from schonflies_env.task import observation as O


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenarios", type=int, default=100)
    ap.add_argument("--variants", action="store_true")
    ap.add_argument("--quick", action="store_true", help="10 scenarios (CI)")
    ap.add_argument("--stride", type=int, default=None,
                    help="the engine table on every STRIDE-th suite episode (default: all; "
                    "--quick: 40)")
    ap.add_argument("--engine-only", action="store_true", help="only the engine table")
    args = ap.parse_args(argv)
    if args.quick:
        args.scenarios = 10
    stride = args.stride or (40 if args.quick else 1)
    if args.engine_only:
        engine_table(stride)
        return 0
    rng = np.random.default_rng(2021)
    scs = [random_scenario(rng, f"random{i}") for i in range(args.scenarios)]
    ctrls = {n: make_controller(n) for n in names()}
    if args.variants:
        ctrls["anfitsm_uncapped"] = make_controller("anfitsm", rho_max=float("inf"))
        ctrls["ctc_40"] = make_controller("ctc", omega_n=40.0)
    t0 = time.perf_counter()
    res = run_suite(ctrls, scs)
    dt = time.perf_counter() - t0
    n_ep = len(ctrls) * len(scs)
    lost = int(np.isfinite(res.loss_time).sum())
    noisy = sum(s.has_noise for s in scs)
    print(f"{len(ctrls)} controllers ({', '.join(ctrls)}) x {len(scs)} random scenarios "
          f"({noisy} noisy) = {n_ep} episodes: {dt:.1f} s ({lost} lost); "
          f"load average {os.getloadavg()[0]:.2f}")
    engine_table(stride)
    return 0


class PD(Controller):
    """Joint PD on the measured state (the generic Python path)."""

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 0))

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        return 400.0 * (obs[:, O.THETA_D] - obs[:, O.THETA]) + \
            8.0 * (obs[:, O.THETA_DOT_D] - obs[:, O.THETA_DOT])


def engine_table(stride: int) -> None:
    """The engine's paths on suite v1's episodes, times measured in this run."""
    eps = list(load_suite(check=False).episodes)[::stride]
    evaluate(eps[:3], ["pid", PD()], progress=False)  # compile / load the kernels first
    rows = []
    t0 = time.perf_counter()
    by_path: dict[str, list] = {}
    for e in eps:
        by_path.setdefault(e.path, []).append(e)
    for path, sub in by_path.items():
        run_suite({"pid": make_controller("pid")}, [e.scenario for e in sub],
                  trajectory=PATHS[path], progress=False)
    t_plain = time.perf_counter() - t0
    for label, pol in (("compiled PID (engine)", "pid"), ("Python PD (engine)", PD())):
        t0 = time.perf_counter()
        evaluate(eps, [pol], progress=False)
        rows.append((label, time.perf_counter() - t0))
    print(f"\nengine on suite v1, {len(eps)} episodes (every {stride}th), load average "
          f"{os.getloadavg()[0]:.2f}")
    print("| path | wall [s] | ratio to the compiled PID (engine) | ratio to the plain runner |")
    print("|---|---:|---:|---:|")
    print(f"| plain runner (run_suite, PID) | {t_plain:.1f} | {t_plain / rows[0][1]:.2f} | 1.00 |")
    for label, t in rows:
        print(f"| {label} | {t:.1f} | {t / rows[0][1]:.2f} | {t / t_plain:.2f} |")


if __name__ == "__main__":
    raise SystemExit(main())
