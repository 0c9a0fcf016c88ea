"""Speed of the plant: model evaluations and control steps per second, single and batched.

    python benchmarks/bench_plant.py [--quick]      # --quick: a few seconds (CI)

Prints a Markdown table.  Every number is a best-of-3 wall-clock rate on this machine
(best of 2 with --quick), and the last rows compare, in the same run, with a baseline a
user would write without the compiled kernels: scipy's ``solve_ivp`` (RK45) over the
public batched API.  Every rate is also given as a ratio to yardsticks measured in the
same run (benchmarks/_yardsticks.py): control steps as simulated s / wall s over
MuJoCo's real-time factor on the same mechanism (RK4, dt = 1e-4), evaluations over
MuJoCo's ``mj_forward`` rate, control steps over Pendulum-v1's ``env.step`` rate.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

# Measure the checkout this file is in (not another install of the package).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba
import numpy as np
from _yardsticks import Yardsticks  # benchmarks/ is sys.path[0]
from numba import njit
from scipy.integrate import solve_ivp

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kernels as K
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.sim.plant import Plant, plant_row
from schonflies_env.sim.scenario import Scenario, named_scenario

REPEATS = 3


def best_rate(fn: Callable[[], int], repeats: int | None = None) -> float:
    """Best of ``repeats`` runs of fn (which returns how many items it did), items/s."""
    best = 0.0
    for _ in range(repeats or REPEATS):
        t0 = time.perf_counter()
        n = fn()
        best = max(best, n / (time.perf_counter() - t0))
    return best


@njit(cache=True)
def _eval_loop(ws, nb, n):
    acc = 0.0
    for _ in range(n):
        w = ws
        K.accel_block(w[K.BW_P], w[K.BW_S], w[K.BW_TAU], w[K.BW_FE], w[K.BW_XDD], w[K.BW_A],
                      w[K.BW_QI], w[K.BW_Y], w[K.BW_ST], w[K.BW_CPS], w[K.BW_SPS], nb,
                      False)  # no joint friction: the rigid plant's dynamics
        acc += ws[K.BW_XDD][2, 0]
    return acc


def _eval_block(p: np.ndarray, pose: np.ndarray, tau: np.ndarray, nb: int):
    ws = K.new_block(nb)
    ws[K.BW_P][:] = p[:K.N_BLOCK_PARAMS, None]  # the rows a block reads (robot, friction)
    ws[K.BW_S][:4] = pose[:, None]
    ws[K.BW_S][4:] = 0.1
    ws[K.BW_TAU][:4] = tau[:, None]  # the joint torque rows (the lag rows: ideal, unused)
    return ws


N = 1024
"""Robots of the batched rows."""


def warm_up(robot: RobotParams, sc: Scenario, p: np.ndarray, G: np.ndarray) -> tuple[Plant, float]:
    """Compile or load every kernel the rows time; the single-robot plant and the
    seconds it took."""
    t0 = time.perf_counter()
    Plant(robot, [sc]).reset(HOME_POSE)
    pl = Plant(robot, [sc])
    pl.reset(HOME_POSE)
    pl.step(G[None])
    Plant(robot, [sc] * 4, parallel=True).reset(HOME_POSE)
    _eval_loop(_eval_block(p, HOME_POSE, G, 1), 1, 10)
    return pl, time.perf_counter() - t0


def eval_rows(robot: RobotParams, p: np.ndarray, G: np.ndarray, X: np.ndarray,
              tau: np.ndarray, scale: float) -> list[tuple[str, float, str]]:
    """Model evaluations: the compiled block kernel, then the public API on ``X``."""
    rows = []
    n_eval = int(2_000_000 * scale)
    for nb in (1, K.BLOCK):
        ws = _eval_block(p, HOME_POSE, G, nb)
        rate = best_rate(lambda ws=ws, nb=nb: (_eval_loop(ws, nb, n_eval // nb),
                                              (n_eval // nb) * nb)[1])
        rows.append((f"forward dynamics, compiled loop, block of {nb}", rate, "evals/s"))

    Xd = np.full((N, 4), 0.1)
    rate = best_rate(lambda: (dyn.forward_dynamics(robot, X, Xd, tau), N)[1])
    rows.append((f"forward_dynamics() public API, batch N={N}", rate, "evals/s"))
    th = kin.inverse_kinematics(robot, X)
    thd = np.zeros((N, 4))
    rate = best_rate(lambda: (dyn.joint_space_model(robot, th, thd, X), N)[1])
    rows.append((f"joint_space_model() (FK + M, C, G), batch N={N}", rate, "evals/s"))
    rate = best_rate(lambda: (dyn.joint_space_model(robot, th[:1], thd[:1], X[:1]), 1)[1])
    rows.append(("joint_space_model() single", rate, "evals/s"))
    return rows


def step_rows(robot: RobotParams, sc: Scenario, pl: Plant, G: np.ndarray, X: np.ndarray,
              tau: np.ndarray, scale: float) -> list[tuple[str, float, str]]:
    """Control steps (one period L = 0.2 ms, integration included): the single-robot plant
    ``pl`` first, then a batch of N from ``X``, serial and threaded."""
    rows = []
    n_single = int(50_000 * scale)

    def single() -> int:
        pl.reset(HOME_POSE)
        tau1 = G[None].copy()
        for _ in range(n_single):
            pl.step(tau1)
        return n_single

    rows.append(("Plant.step, single robot", best_rate(single), "control steps/s"))
    for parallel in (False, True):
        pb = Plant(robot, [sc] * N, parallel=parallel)
        pb.reset(X)
        taub = tau.copy()
        n_b = max(3, int(200 * scale))

        def batch(pb=pb, taub=taub, n_b=n_b) -> int:
            for _ in range(n_b):
                pb.step(taub)
            return n_b * N

        r = best_rate(batch)
        label = f"Plant.step, batch N={N}, {'threads=' + str(numba.get_num_threads()) if parallel else 'serial'}"  # noqa: E501
        rows.append((label, r, "control steps/s"))
    return rows


def baseline_rows(robot: RobotParams, sim: SimConfig, G: np.ndarray, scale: float,
                  quick: bool, rate_single: float) -> list[tuple[str, float, str]]:
    """Baseline: solve_ivp over the public API, one robot, one control period per call;
    and the single-robot plant's ``rate_single`` over it."""
    n_base = int(200 * scale) + (5 if quick else 20)

    def baseline() -> int:
        s = np.r_[HOME_POSE, np.zeros(4)]
        for _ in range(n_base):
            sol = solve_ivp(lambda t, y: np.r_[y[4:], dyn.forward_dynamics(robot, y[:4], y[4:],
                                                                           G)[0]],
                            (0.0, sim.sample_time), s, method="RK45", rtol=1e-10, atol=1e-12)
            s = sol.y[:, -1]
        return n_base

    rate_base = best_rate(baseline, repeats=1)
    return [("baseline: solve_ivp(RK45) over the public API, single", rate_base,
             "control steps/s"),
            ("  ratio compiled Plant.step / baseline", rate_single / rate_base, "x")]


def print_table(rows: list[tuple[str, float, str]], sim: SimConfig, warm: float, quick: bool,
                t_start: float) -> None:
    """The Markdown table of ``rows`` with the yardsticks' columns, under the header."""
    yard = Yardsticks(quick=quick)
    L = sim.sample_time
    print(f"# bench_plant — {platform.processor() or platform.machine()}, "
          f"{numba.get_num_threads()} numba threads, L = {L * 1e3:g} ms, "
          f"substeps = {sim.substeps}; warm-up (compile or cache load) {warm:.1f} s\n")
    print(yard.header() + "\n")
    print("| what | rate | unit | simulated s / wall s | vs MuJoCo | vs Pendulum-v1 |")
    print("|---|---:|---|---:|---:|---:|")
    for name, r, unit in rows:
        if unit == "control steps/s":
            cols = (f"{r * L:,.1f}", yard.vs_mujoco_sim(r * L), yard.vs_pendulum(r))
        elif unit == "evals/s":
            unit_mj = " mj_forward" if yard.mujoco_forward else ""
            cols = ("", yard.vs_mujoco_evals(r) + unit_mj, "")
        else:
            cols = ("", "", "")
        print(f"| {name} | {r:,.1f} | {unit} | {' | '.join(cols)} |")
    print("\nvs MuJoCo: control steps/s x L over MuJoCo's simulated s / wall s (RK4, "
          "dt = 1e-4, same mechanism), or evaluations over mj_forward/s; vs Pendulum-v1: "
          "control steps/s over its env.step/s.")
    print("Target: single-robot control steps >= 20,000/s.  "
          f"Total {time.perf_counter() - t_start:.1f} s.")


def main(argv: list[str] | None = None) -> None:
    global REPEATS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: fewer steps, best of 2 (CI smoke run)")
    args = ap.parse_args(argv)
    scale = 0.02 if args.quick else 1.0
    if args.quick:
        REPEATS = 2
    t_start = time.perf_counter()

    robot = RobotParams()
    sim = SimConfig()
    sc = named_scenario("paper")
    # the plant's parameter row (the robot, then its drive train: ideal here)
    p = plant_row(dataclasses.replace(sc, faults=()), robot, sim)
    G = dyn.gravity_vector(robot, HOME_POSE)
    pl, warm = warm_up(robot, sc, p, G)
    X = np.tile(HOME_POSE, (N, 1)) + np.linspace(-0.05, 0.05, N)[:, None] * [1, 0.5, 0.2, 1]
    tau = np.tile(G, (N, 1))
    rows = eval_rows(robot, p, G, X, tau, scale)
    steps = step_rows(robot, sc, pl, G, X, tau, scale)
    rows += steps + baseline_rows(robot, sim, G, scale, args.quick, steps[0][1])
    print_table(rows, sim, warm, args.quick, t_start)


if __name__ == "__main__":
    main()
