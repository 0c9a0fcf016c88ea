"""Animate one episode of a registered controller with the FDI's flags:

    python -m baselines.animate --controller anfitsm --scenario paper --out paper.gif

(:func:`schonflies_env.envs.animate.record_episode` draws it; this layer builds the
controller and the TDE-residual FDI, Eqs. 42-43, that the env layer does not know.)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.fdi import TDEResidual, calibrate_thresholds
from controllers.registry import make_controller
from schonflies_env.envs.animate import RENDER_FPS, act, record_episode
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O


class OnlineFDI:
    """The TDE-residual FDI online: ``alarm(obs, info)`` = |r_f,i| > Z_i from the warm-up
    on, with thresholds Z calibrated on a fault-free run (see :func:`calibrated_fdi`)."""

    def __init__(self, residual: Any, thresholds: np.ndarray) -> None:
        self.residual = residual
        self.thresholds = np.asarray(thresholds, float)
        self.state = residual.initial_state(1)

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        _, rf = self.residual.update(np.asarray(obs, float)[None, :O.OBS_DIM], self.state)
        if obs[O.TIME] < self.residual.params.warmup:
            return np.zeros(4, bool)
        return np.abs(rf[0]) > self.thresholds


def calibrated_fdi(make_env: Callable[[Any], gym.Env], controller: str, scenario: Scenario,
                   seed: int) -> OnlineFDI:
    """An :class:`OnlineFDI` whose thresholds come from one run of ``controller`` on
    ``scenario`` without its faults (same plant, same noise), as Eq. 43 prescribes."""
    env = make_env(dataclasses.replace(scenario, faults=(), name=scenario.name + "_nofault"))
    core = env.unwrapped.core  # type: ignore[attr-defined]
    residual = TDEResidual(nominal=core.nominal, sim=core.sim)
    policy = make_controller(controller, nominal=core.nominal, sim=core.sim)
    obs, _ = env.reset(seed=seed)
    state, mem, start, done = None, residual.initial_state(1), True, False
    ts, rfs = [obs[O.TIME]], [np.zeros(4)]
    residual.update(obs[None, :O.OBS_DIM], mem)
    while not done:
        a, state = act(policy, obs, state, start)
        obs, _, term, trunc, _ = env.step(a)
        _, rf = residual.update(obs[None, :O.OBS_DIM], mem)
        ts.append(obs[O.TIME])
        rfs.append(rf[0])
        start, done = False, bool(term or trunc)
    z = calibrate_thresholds(np.asarray(ts), np.asarray(rfs), residual.params)
    return OnlineFDI(TDEResidual(nominal=core.nominal, sim=core.sim), z)


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring)."""
    ap = argparse.ArgumentParser(description="Write a GIF or MP4 of one episode of a "
                                 "registered controller on a scenario.")
    ap.add_argument("--controller", default="anfitsm", help="registered controller name")
    ap.add_argument("--scenario", default="paper", help="scenario name or JSON file")
    ap.add_argument("--out", default="paper.gif", help=".gif or .mp4")
    ap.add_argument("--env-id", default="SchonfliesFTC-v0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fps", type=float, default=RENDER_FPS)
    ap.add_argument("--speed", type=float, default=1.0,
                    help="simulated seconds per video second (0.25 = 4x slow motion)")
    ap.add_argument("--every", type=int, default=None, help="steps per frame (overrides --speed)")
    ap.add_argument("--no-fdi", action="store_true", help="show the fault ground truth only")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    import schonflies_env  # noqa: F401  (registers the ids)

    def make_env(scenario: Any) -> gym.Env:
        return gym.make(args.env_id, scenario=scenario, render_mode="rgb_array")

    try:
        env = make_env(args.scenario)
        env.reset(seed=args.seed)
        core = env.unwrapped.core  # type: ignore[attr-defined]
        policy = make_controller(args.controller, nominal=core.nominal, sim=core.sim)
        alarm = None
        if not args.no_fdi:
            alarm = calibrated_fdi(make_env, args.controller, env.unwrapped.scenario,
                                   args.seed)
        out = record_episode(env, policy, args.out, every=args.every, fps=args.fps,
                             speed=args.speed, alarm=alarm, seed=args.seed)
    except (ValueError, OSError, ImportError) as exc:
        print(f"animate: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out['path']}: {out['frames']} frames (every {out['every']} steps of "
          f"{out['steps']}) at {out['fps']:g} fps, {out['speed']:g}x; simulate "
          f"{out['simulate_s']:.1f} s, draw {out['draw_s']:.1f} s "
          f"({1e3 * out['draw_s'] / max(1, out['frames'] - 1):.1f} ms/frame), encode "
          f"{out['encode_s']:.1f} s; total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
