"""Speed of SchonfliesFTC-v0: single env, native batch, PPO next to Pendulum-v1, memory.

    nice -n 10 python benchmarks/bench_env.py            # full run (~5 min + the paper run)
    python benchmarks/bench_env.py --quick               # a few seconds (CI): short runs,
                                                         # no profile/paper/PPO/memory
    python benchmarks/bench_env.py --skip-paper --skip-ppo --skip-memory

Prints Markdown tables.  Rates are best-of-3 wall-clock on this machine (it is shared:
the load average is printed with the results).  Every control step replays a recorded
ANFITSM-TDE episode on the paper scenario, so the plant does exactly the work of a real
closed loop (17,500 periods, fault from 1.5 s) while the policy costs nothing; the batch
tiles that action sequence over its N sub-environments (--quick records only the first
QUICK_STEPS periods).  Ratios (PPO here vs PPO on Pendulum-v1, the plant vs the whole
environment) are measured in the same run, and so are the yardsticks of
benchmarks/_yardsticks.py: every rate is also printed as simulated s / wall s (control
steps/s x L) over MuJoCo's real-time factor on the same mechanism (RK4, dt = 1e-4), and
as control steps/s over gymnasium Pendulum-v1's env.step/s.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

# Measure the checkout this file is in (not another install of the package).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gymnasium as gym
import numba
import numpy as np
from _yardsticks import Yardsticks  # benchmarks/ is sys.path[0]

import schonflies_env  # noqa: F401  (registers the environment)
from schonflies_env import ENV_ID
from schonflies_env.robot.dynamics import gravity_vector
from schonflies_env.robot.params import SimConfig
from schonflies_env.sim.plant import NOISE_BLOCK
from schonflies_env.sim.scenario import named_scenario
from schonflies_env.task.episode import OUT_PERIODS, EpisodeBatch

L = SimConfig().sample_time
QUICK_STEPS = 1500


def run_to_end(b: EpisodeBatch) -> int:
    """Step every episode of ``b`` to its end under the held ``b.action``, in chunks of
    at most NOISE_BLOCK periods (the most EpisodeBatch.step takes in one call).
    Returns the periods robot 0 stepped (OUT_PERIODS counts those of the last call)."""
    left, done = b.k_end, 0
    while left > 0:
        k = min(NOISE_BLOCK, left)
        b.step(None, k)
        done += int(b.out[0, OUT_PERIODS])
        left -= k
    return done


def best_of(fn: Callable[[], tuple[int, float]], repeats: int = 3) -> float:
    """Best rate of ``repeats`` runs of fn, which returns (items, seconds).  A single run
    (--quick) is preceded by an untimed one, so that no compile or cache load is timed."""
    if repeats == 1:
        fn()
    return max(n / dt for n, dt in (fn() for _ in range(repeats)))


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def record_actions(scenario: str = "paper", max_steps: int | None = None) -> np.ndarray:
    """The normalised actions of one ANFITSM-TDE episode (float32, as a policy gives them),
    or of its first ``max_steps`` control periods."""
    from controllers import make_controller

    env = gym.make(ENV_ID, scenario=scenario)
    ctrl = make_controller("anfitsm")
    obs, _ = env.reset(seed=0)
    acts, state = [], None
    while True:
        a, state = ctrl.predict(obs, state)
        a = a.astype(np.float32)
        acts.append(a)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc or len(acts) == max_steps:
            return np.array(acts)


# ----------------------------------------------------------------------------- single


def bench_single(acts: np.ndarray, repeats: int) -> dict[str, float]:
    env = gym.make(ENV_ID)  # OrderEnforcing(PassiveEnvChecker(SchonfliesFTCEnv))
    raw = env.unwrapped

    def run(e):
        def f():
            e.reset(seed=0)
            step = e.step
            t0 = time.perf_counter()
            for a in acts:
                step(a)
            return len(acts), time.perf_counter() - t0
        return f

    b = EpisodeBatch([named_scenario("paper")], parallel=False)
    a2 = acts.astype(np.float64).reshape(-1, 1, 4)

    def batch():
        b.reset(seeds=[0])
        buf, step = b.action, b.step
        t0 = time.perf_counter()
        for a in a2:
            buf[:] = a
            step()
        return len(a2), time.perf_counter() - t0

    # The compiled step alone: one call holds the gravity torque over the whole episode
    # (robot at rest on the nominal model; a wide bound so the moving reference does not
    # end it): the cost of the plant and the reward without any Python or dispatch.
    bk = EpisodeBatch([named_scenario("nominal")], error_bound=100.0, parallel=False)
    g = gravity_vector(bk.nominal, bk.ref[0, 12:16]) / bk.sim.tau_max

    def kernel_only():
        bk.reset()
        bk.action[:] = g
        t0 = time.perf_counter()
        done = run_to_end(bk)
        dt = time.perf_counter() - t0
        assert done == bk.k_end, (done, bk.k_end)
        return bk.k_end, dt

    from controllers import make_controller

    ctrl = make_controller("anfitsm")
    n_quick = len(acts)

    def quick_start():
        """The README's quick start loop, as written there: the controller's predict (with
        ``episode_start``) and gym.make's step."""
        obs, _ = env.reset(seed=0)
        state, start, step, predict = None, True, env.step, ctrl.predict
        t0 = time.perf_counter()
        for _ in range(n_quick):
            a, state = predict(obs, state=state, episode_start=[start])
            obs, _, term, trunc, _ = step(a)
            start = False
            if term or trunc:
                break
        return n_quick, time.perf_counter() - t0

    return {"gym.make": best_of(run(env), repeats), "unwrapped": best_of(run(raw), repeats),
            "EpisodeBatch.step": best_of(batch, repeats),
            "compiled loop": best_of(kernel_only, repeats),
            "quick start (ANFITSM-TDE predict + gym.make step)": best_of(quick_start, repeats)}


# ----------------------------------------------------------------------------- batch


def bench_batch(n: int, acts: np.ndarray, steps: int, repeats: int,
                parallel: bool | None = None, k: int = 1) -> dict[str, float]:
    """Control steps/s of N sub-environments; with k > 1 a torque agent holding each
    action over k periods (every k-th recorded action)."""
    venv = gym.make_vec(ENV_ID, num_envs=n, parallel=parallel, agent_period=k)
    tiled = [np.broadcast_to(a.astype(np.float64), (n, 4)) for a in acts[:steps * k:k]]

    def via_vector_env():
        venv.reset(seed=0)
        t0 = time.perf_counter()
        for a in tiled:
            venv.step(a)
        return n * k * len(tiled), time.perf_counter() - t0

    b = venv.unwrapped.batch

    def via_batch():
        b.reset()
        t0 = time.perf_counter()
        for a in tiled:
            b.step(a, k)
        return n * k * len(tiled), time.perf_counter() - t0

    from controllers import make_controller

    ctrl = make_controller("anfitsm")

    def with_predict():
        """ANFITSM-TDE's batched predict on every sub-environment, then the vector step."""
        obs, _ = venv.reset(seed=0)
        state = None
        t0 = time.perf_counter()
        for _ in tiled:
            a, state = ctrl.predict(obs, state)
            obs, *_ = venv.step(a)
        return n * k * len(tiled), time.perf_counter() - t0

    out = {"vector env": best_of(via_vector_env, repeats),
           "EpisodeBatch": best_of(via_batch, repeats), "threaded": b.threaded}
    if k == 1:
        out["with predict"] = best_of(with_predict, repeats)
    return out


# ----------------------------------------------------------------------------- fidelity


def bench_fidelity(acts: np.ndarray, repeats: int, n_steps: int) -> list[tuple[str, float,
                                                                               float]]:
    """(case, ideal steps/s, industrial steps/s) of the drive train (docs/fidelity.md):
    ``gym.make`` replaying the recorded actions open loop (a wide error bound; an episode
    that still ends is reset and goes on) and the native vector env with N = 1024 (auto
    kernel, tiled actions).  The two levels alternate within each repeat, so both see the
    same load."""
    def single(level: str) -> Callable[[], tuple[int, float]]:
        env = gym.make(ENV_ID, fidelity=level, error_bound=np.pi)

        def f() -> tuple[int, float]:
            env.reset(seed=0)
            step = env.step
            t0 = time.perf_counter()
            for a in acts:
                _, _, term, trunc, _ = step(a)
                if term or trunc:
                    env.reset(seed=0)
            return len(acts), time.perf_counter() - t0
        return f

    def batch(level: str) -> Callable[[], tuple[int, float]]:
        n = 1024
        venv = gym.make_vec(ENV_ID, num_envs=n, fidelity=level, error_bound=np.pi)
        tiled = [np.broadcast_to(a.astype(np.float64), (n, 4)) for a in acts[:n_steps]]

        def f() -> tuple[int, float]:
            venv.reset(seed=0)
            t0 = time.perf_counter()
            for a in tiled:
                venv.step(a)
            return n * len(tiled), time.perf_counter() - t0
        return f

    rows = []
    for case, make in (("single env (gym.make)", single), ("vector env, N = 1024", batch)):
        fns = {lv: make(lv) for lv in ("ideal", "industrial")}
        for fn in fns.values():
            fn()  # compile / warm
        best = {lv: 0.0 for lv in fns}
        for _ in range(2 * repeats + 1):  # best of 7 alternations (3 with --quick)
            for lv, fn in fns.items():
                n, dt = fn()
                best[lv] = max(best[lv], n / dt)
        rows.append((case, best["ideal"], best["industrial"]))
    return rows


# ----------------------------------------------------------------------------- PPO


def ppo_rate(make_venv: Callable[[], object], total: int, n_steps: int) -> float:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)  # small MLPs on a shared 2-core machine (both runs alike)
    venv = make_venv()
    model = PPO("MlpPolicy", venv, n_steps=n_steps, seed=0, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=total)
    dt = time.perf_counter() - t0
    venv.close()
    return model.num_timesteps / dt


def bench_ppo(total: int, n_steps: int) -> dict[str, float]:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv

    out = {}
    out["Pendulum-v1"] = ppo_rate(lambda: make_vec_env("Pendulum-v1", n_envs=8, seed=0),
                                  total, n_steps)
    out["SchonfliesFTC-v0 (base none, k = 1)"] = ppo_rate(
        lambda: VecMonitor(SchonfliesSB3VecEnv(8)), total, n_steps)
    out["SchonfliesFTC-v0 (base anfitsm, k = 10)"] = ppo_rate(
        lambda: VecMonitor(SchonfliesSB3VecEnv(8, base="anfitsm")), total, n_steps)
    return out


# ----------------------------------------------------------------------------- memory


def memory_run(kind: str, total: int, acts: np.ndarray, samples: int = 10) -> list[float]:
    """RSS [MB] at ``samples`` evenly spaced points of a ``total``-step run."""
    if kind == "single":
        env = gym.make(ENV_ID)
        env.reset(seed=0)
        step, reset = env.step, env.reset
        actions = acts
    else:
        env = gym.make_vec(ENV_ID, num_envs=8, scenario="random")
        env.reset(seed=0)
        step, reset = env.step, None
        actions = [np.broadcast_to(a.astype(np.float64), (8, 4)) for a in acts]
    out = []
    every = total // samples
    k = 0
    for i in range(total):
        _, _, term, trunc, _ = step(actions[k])
        k += 1
        if reset is not None and (term or trunc):
            reset()
            k = 0
        elif k == len(actions):
            k = 0
        if (i + 1) % every == 0:
            out.append(rss_mb())
    env.close()
    return out


# ----------------------------------------------------------------------------- profile


def profile_period() -> dict[str, float]:
    """Where a control period's time goes, in µs per robot, from compiled loops over the
    plant's block kernels (schonflies_env.robot.kernels): one task-space forward-dynamics
    evaluation for a block of 1 and of K.BLOCK robots (SIMD across the block), the plant's
    control period (RK4 = 4 evaluations + measurement + fault) for 1 and 1024 robots, and
    the episode kernel's period (+ error, reward, observation)."""
    from numba import njit

    from schonflies_env.robot import kernels as K
    from schonflies_env.sim.plant import plant_step_batch

    @njit(cache=False)
    def accel_loop(ws, nb, n):
        acc = 0.0
        for _ in range(n):
            w = ws
            K.accel_block(w[K.BW_P], w[K.BW_S], w[K.BW_TAU], w[K.BW_FE], w[K.BW_XDD], w[K.BW_A],
                          w[K.BW_QI], w[K.BW_Y], w[K.BW_ST], w[K.BW_CPS], w[K.BW_SPS], nb,
                          False)
            acc += ws[K.BW_XDD][0, 0]
        return acc

    @njit(cache=False)
    def period_loop(P, S0, JS0, TAU, KIDX, F, FEXT, NBLK, NPOS, NOISY, tau_max, h, MEAS, TOUT,
                    ST, n):
        S, JS = S0.copy(), JS0.copy()
        for _ in range(n):
            S[:] = S0
            JS[:] = JS0
            plant_step_batch(P, S, JS, TAU, KIDX, 2e-4, F, FEXT, NBLK, NPOS, NOISY, tau_max, h,
                             1, MEAS, TOUT, ST)
        return S[0, 0]

    b = EpisodeBatch([named_scenario("nominal")], error_bound=100.0, parallel=False)
    b.reset()
    p, s, js = b.plant.params[0], b.plant.state[0].copy(), b.plant.js[0].copy()
    tau = gravity_vector(b.nominal, s[:4])

    def timed(f, a, n_items):
        f(*a[:-1], 10)
        best = min(_t(f, *a) for _ in range(3))
        return best / n_items * 1e6

    def _t(f, *a):
        t0 = time.perf_counter()
        f(*a)
        return time.perf_counter() - t0

    out = {}
    for nb in (1, K.BLOCK):
        ws = K.new_block(nb)
        ws[K.BW_P][:] = p[:K.N_BLOCK_PARAMS, None]
        ws[K.BW_S][:] = s[:, None]
        ws[K.BW_TAU][:4] = tau[:, None]
        n = 400_000 // nb
        out[f"forward dynamics, block of {nb} (per robot)"] = timed(accel_loop, (ws, nb, n),
                                                                    n * nb)
    for N in (1, 1024):
        n = 100_000 // N + 20
        args = (np.tile(p, (N, 1)), np.tile(s, (N, 1)), np.tile(js, (N, 1)), np.tile(tau, (N, 1)),
                np.zeros(N, dtype=np.int64), np.tile(b.plant.faults[0], (N, 1, 1)),
                np.zeros((N, 4)), np.zeros((N, 1, 8)), np.zeros(N, dtype=np.int64),
                np.zeros(N, dtype=np.bool_), b.sim.tau_max, b.sim.h, np.empty((N, 8)),
                np.empty((N, 8)), np.zeros(N, dtype=np.int64), n)
        out[f"plant period, {N} robot(s) (per robot)"] = timed(period_loop, args, n * N)
    b.action[:] = tau / b.sim.tau_max

    def episode_kernel():
        b.reset()
        t0 = time.perf_counter()
        run_to_end(b)
        return b.k_end, time.perf_counter() - t0

    out["episode period (plant + reward + obs)"] = 1e6 / best_of(episode_kernel)
    return out


# ----------------------------------------------------------------------------- paper


def paper_time() -> str:
    try:
        import baselines.paper  # noqa: F401
    except ImportError:
        return "n/a (baselines.paper not found)"
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "baselines.paper", "--out", d,
                            "--no-progress"], capture_output=True, text=True)
        dt = time.perf_counter() - t0
    if r.returncode != 0:
        return f"failed ({r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode})"
    return f"{dt:.1f} s wall (`python -m baselines.paper`, compile and figures included)"


# ----------------------------------------------------------------------------- tables


def table_single(acts: np.ndarray, repeats: int, yard: Yardsticks) -> None:
    """The single environment's paths (:func:`bench_single`), with the quick start's share
    of gym.make."""
    s = bench_single(acts, repeats)
    print("## Single environment (control steps/s, L = 0.2 ms)\n")
    print("| path | steps/s | simulated s / wall s | vs MuJoCo | vs Pendulum-v1 |")
    print("|---|---:|---:|---:|---:|")
    for k, v in s.items():
        print(f"| {k} | {v:,.0f} | {v * L:.1f} | {yard.vs_mujoco_sim(v * L)} | "
              f"{yard.vs_pendulum(v)} |")
    qs = s["quick start (ANFITSM-TDE predict + gym.make step)"]
    print(f"\nquick start / gym.make (same run): {qs / s['gym.make']:.0%}\n")


def table_batch(acts: np.ndarray, repeats: int, yard: Yardsticks, q: bool) -> None:
    """The native vector env over N, kernel and k (:func:`bench_batch`), then the same
    runs with ANFITSM-TDE's batched predict."""
    print("## Batch (native vector env, same-step autoreset; threaded = numba prange over "
          "2 chunks; k = control periods per step, a torque agent holding its action)\n")
    print("| N | k | kernel | vector env steps/s | simulated s / wall s | vs MuJoCo | "
          "vs Pendulum-v1 | EpisodeBatch steps/s |")
    print("|---:|---:|:---:|---:|---:|---:|---:|---:|")
    configs = ((1, None, 1), (64, False, 1), (64, True, 1), (64, None, 1),
               (1024, False, 1), (1024, True, 1), (1024, None, 1), (1024, True, 10),
               (1024, None, 10))
    if q:
        configs = ((1, None, 1), (64, None, 1), (1024, None, 1), (1024, None, 10))
    predict_rows: list[tuple[int, str, float, float]] = []
    for n, par, k in configs:
        steps = {1: 5000, 64: 2000, 1024: 300}[n] // (10 if q else 1) // k
        r = bench_batch(n, acts, steps, repeats, par, k)
        mode = "threaded" if r["threaded"] else "serial"
        if par is None and n >= 64:
            mode = f"auto (-> {mode})"
        v = r["vector env"]
        print(f"| {n} | {k} | {mode} | {v:,.0f} | {v * L:.1f} | {yard.vs_mujoco_sim(v * L)} "
              f"| {yard.vs_pendulum(v)} | {r['EpisodeBatch']:,.0f} |")
        if "with predict" in r:
            predict_rows.append((n, mode, r["with predict"], v))
    print("\nWith ANFITSM-TDE's batched predict before every vector step (same run):\n")
    print("| N | kernel | steps/s with predict | of the vector env alone |")
    print("|---:|:---:|---:|---:|")
    for n, mode, w, v in predict_rows:
        print(f"| {n} | {mode} | {w:,.0f} | {w / v:.0%} |")
    print()


def table_fidelity(acts: np.ndarray, repeats: int, q: bool) -> None:
    """The industrial drive train's cost over the ideal plant (:func:`bench_fidelity`)."""
    steps = 30 if q else 300
    print("## Drive train: the industrial plant's step cost over the ideal one "
          "(docs/fidelity.md; same run, levels alternating; target <= 1.5x)\n")
    print("| case | ideal steps/s | industrial steps/s | cost ratio industrial / ideal |")
    print("|---|---:|---:|---:|")
    for case, ideal, ind in bench_fidelity(acts, repeats, steps):
        print(f"| {case} | {ideal:,.0f} | {ind:,.0f} | {ideal / ind:.2f}x |")
    print()


def table_profile() -> None:
    """Where a control period's time goes (:func:`profile_period`), or why it could not be
    measured."""
    try:
        prof = profile_period()
    except Exception as exc:  # private kernels: their signatures may change
        print(f"profile unavailable: {type(exc).__name__}: {exc}\n")
    else:
        print("## Profile of one control period (compiled loops, one thread)\n")
        print("| part | µs |")
        print("|---|---:|")
        for k, v in prof.items():
            print(f"| {k} | {v:.2f} |")
        print()


def table_ppo(q: bool) -> None:
    """PPO's training throughput here against Pendulum-v1 (:func:`bench_ppo`)."""
    total, n_steps = (4096, 256) if q else (32768, 2048)
    r = bench_ppo(total, n_steps)
    pend = r["Pendulum-v1"]
    print(f"## PPO training throughput (8 envs, n_steps = {n_steps}, "
          f"{total} timesteps, torch 1 thread)\n")
    print("| environment | env steps/s | vs Pendulum-v1 |")
    print("|---|---:|---:|")
    for k, v in r.items():
        print(f"| {k} | {v:,.0f} | {v / pend:.0%} |")
    print()


def table_memory(acts: np.ndarray, q: bool) -> None:
    """Resident memory over a long run of the single and the vector env
    (:func:`memory_run`)."""
    total = 100_000 if q else 1_000_000
    print(f"## Resident memory over {total:,} steps (MB, 10 samples)\n")
    for kind in ("single", "batch"):
        m = memory_run(kind, total, acts)
        label = "single env (gym.make)" if kind == "single" else \
            "vector env N = 8, random scenarios"
        print(f"* {label}: {' '.join(f'{x:.1f}' for x in m)}  "
              f"(growth after the first sample: {m[-1] - m[0]:+.1f} MB)")
    print()


# ----------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds (CI smoke run): short runs, best of 1, and no "
                         "profile, paper, PPO or memory part")
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--skip-ppo", action="store_true")
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--skip-profile", action="store_true")
    args = ap.parse_args(argv)
    q = args.quick
    repeats = 1 if q else 3
    if q:
        args.skip_paper = args.skip_ppo = args.skip_memory = args.skip_profile = True
    print(f"# bench_env — {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, numba {numba.__version__} "
          f"({numba.config.THREADING_LAYER} layer, {numba.get_num_threads()} threads), "
          f"load average at start {os.getloadavg()[0]:.2f}\n")
    t0 = time.perf_counter()
    acts = record_actions(max_steps=QUICK_STEPS if q else None)
    print(f"recorded one ANFITSM-TDE episode on 'paper': {len(acts)} control steps "
          f"{'(--quick: its start) ' if q else ''}"
          f"({time.perf_counter() - t0:.1f} s, compile included)\n")
    yard = Yardsticks(quick=q)
    print(yard.header() + "\n")

    table_single(acts, repeats, yard)
    table_batch(acts, repeats, yard, q)
    table_fidelity(acts, repeats, q)
    if not args.skip_profile:
        table_profile()
    if not args.skip_paper:
        print(f"Paper's full comparison: {paper_time()}\n")
    if not args.skip_ppo:
        table_ppo(q)
    if not args.skip_memory:
        table_memory(acts, q)
    try:
        layer = numba.threading_layer()
    except ValueError:  # no threaded kernel ran
        layer = "none loaded"
    print(f"numba threading layer used: {layer}; load average at end "
          f"{os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
