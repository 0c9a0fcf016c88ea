"""Episode animations: :func:`record_episode` writes a GIF or MP4 of one episode, and

    python -m schonflies_env.envs.animate --controller anfitsm --scenario paper --out paper.gif

does so for a registered controller (loaded by name through
:data:`~schonflies_env.envs.residual.BASE_FACTORY`, as the residual core loads its base: the
env layer never imports the controllers), with the FDI's flags (``--fdi``, default on).

Playback speed: ``metadata["render_fps"]`` = 30 frames per second of video, and by default
one frame per 1/30 s of *simulated* time (``every = round(speed / (fps · dt))`` steps,
167 steps at k = 1, dt = 0.2 ms), i.e. real time (``speed`` = 1); ``speed`` = 0.25 is 4x
slow motion.  The 3.5 s paper episode is 105 frames at 1x.

Needs the ``anim`` extra (``pip install "schonflies-ftc[anim]"``: imageio with pillow for GIF,
imageio-ffmpeg for MP4).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from schonflies_env.envs.residual import resolve_base
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O

RENDER_FPS = 30
FDI_RESIDUAL = "controllers.fdi:TDEResidual"
"""The TDE-residual generator (Eq. 42) the CLI's FDI uses, ``module:name``, loaded on use."""
FDI_THRESHOLDS = "controllers.fdi:calibrate_thresholds"
"""Its threshold calibration (Eq. 43) from fault-free runs, loaded on use."""

Alarm = Callable[[np.ndarray, dict], np.ndarray]
"""``alarm(obs, info) -> (4,) bool``: called after every step with its observation/info."""


def _load(path: str) -> Any:
    module, attr = path.split(":")
    return getattr(importlib.import_module(module), attr)


def _act(policy: Any, obs: np.ndarray, state: Any, start: bool) -> tuple[np.ndarray, Any]:
    if hasattr(policy, "predict"):
        a, state = policy.predict(obs[None], state=state, episode_start=np.array([start]))
        return np.asarray(a).reshape(-1), state
    return np.asarray(policy(obs)), state


def frame_every(fps: float, speed: float, dt: float) -> int:
    """Steps between frames for ``speed`` x real time at ``fps`` (at least 1)."""
    return max(1, round(speed / (fps * dt)))


def record_episode(env: gym.Env, policy: Any, path: str | Path, every: int | None = None,
                   fps: float = RENDER_FPS, speed: float = 1.0,
                   alarm: Alarm | np.ndarray | None = None, seed: int | None = 0,
                   options: dict | None = None) -> dict[str, Any]:
    """Run one episode of ``env`` with ``policy`` and write every ``every``-th step's frame
    (and the last) to ``path`` (``.gif``: pillow; ``.mp4``: ffmpeg) at ``fps``.

    :param policy: an SB3-style ``predict(obs, state, episode_start)`` (a controller, a
        trained model) or a function ``obs -> action``.
    :param every: steps per frame; default :func:`frame_every` (``speed`` x real time).
    :param alarm: the FDI's flags: ``alarm(obs, info) -> (4,) bool`` called every step, or
        a (steps, 4) bool array; None shows the fault ground truth only.
    :returns: frames, steps, every, fps, speed, and the seconds spent simulating, drawing
        and encoding.
    """
    import imageio.v2 as imageio

    path = Path(path)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise ValueError(f"write a .gif or .mp4, got {path.name!r}")
    core = env.unwrapped.core  # type: ignore[attr-defined]
    every = frame_every(fps, speed, core.dt) if every is None else int(every)
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    obs, _ = env.reset(seed=seed, options=options)
    frames: list[np.ndarray] = [core.render(0)]
    t_sim = t_draw = 0.0
    state, start, done, steps = None, True, False, 0
    since = np.full(4, np.nan)  # first alarm time per actuator, seen at every step
    while not done:
        t0 = time.perf_counter()
        action, state = _act(policy, obs, state, start)
        obs, _, term, trunc, info = env.step(action)
        flags = None
        if callable(alarm):
            flags = np.asarray(alarm(obs, info), bool)
        elif alarm is not None:
            flags = np.asarray(alarm[min(steps, len(alarm) - 1)], bool)
        steps += 1
        if flags is not None:
            since[flags & np.isnan(since)] = steps * core.dt
        start, done = False, bool(term or trunc)
        t1 = time.perf_counter()
        t_sim += t1 - t0
        if steps % every == 0 or done:
            frames.append(core.render(0, flags, None if flags is None else since))
            t_draw += time.perf_counter() - t1
    t0 = time.perf_counter()
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    else:
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7) as w:
            for f in frames:
                w.append_data(f)
    return {"frames": len(frames), "steps": steps, "every": every, "fps": fps, "speed": speed,
            "simulate_s": t_sim, "draw_s": t_draw, "encode_s": time.perf_counter() - t0,
            "path": str(path)}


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
    residual = _load(FDI_RESIDUAL)(nominal=core.nominal, sim=core.sim)
    policy = resolve_base(controller, core.nominal, core.sim)
    obs, _ = env.reset(seed=seed)
    state, mem, start, done = None, residual.initial_state(1), True, False
    ts, rfs = [obs[O.TIME]], [np.zeros(4)]
    residual.update(obs[None, :O.OBS_DIM], mem)
    while not done:
        a, state = _act(policy, obs, state, start)
        obs, _, term, trunc, _ = env.step(a)
        _, rf = residual.update(obs[None, :O.OBS_DIM], mem)
        ts.append(obs[O.TIME])
        rfs.append(rf[0])
        start, done = False, bool(term or trunc)
    z = _load(FDI_THRESHOLDS)(np.asarray(ts), np.asarray(rfs), residual.params)
    return OnlineFDI(_load(FDI_RESIDUAL)(nominal=core.nominal, sim=core.sim), z)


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
        policy = resolve_base(args.controller, core.nominal, core.sim)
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
