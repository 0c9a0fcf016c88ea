"""Wall time of run_suite: every registered controller x 100 random scenarios x one full
episode (3.5 s, 17,500 control periods), in the compiled closed loop.

    python -m benchmarks.bench_suite [--scenarios 100] [--variants]

``--variants`` adds two tuning-grid points (ANFITSM-TDE with ρ_max = inf, CTC with
ω_n = 40) to the five registered controllers: seven controllers.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from baselines.runner import run_suite
from controllers.registry import make_controller, names
from schonflies_env.sim.scenario import random_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenarios", type=int, default=100)
    ap.add_argument("--variants", action="store_true")
    args = ap.parse_args(argv)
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
