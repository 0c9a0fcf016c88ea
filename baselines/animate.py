"""Animate one episode of a registered controller with the FDI's flags:

    python -m baselines.animate --controller anfitsm --scenario paper --out paper.gif
    python -m baselines.animate --thresholds thresholds.json ...   # a calibrated detector

This layer builds the controller and the TDE-residual FDI, Eqs. 42-43, that the env layer
does not know, and runs the episodes on the engine's one Python episode loop
(:func:`baselines.engine.loop.run_vector`, a vector env of one playing exactly what the
single env ``--env-id`` would), its meters keeping the FDI's residuals and drawing the
frames (the env layer's renderer and encoder:
:func:`schonflies_env.envs.animate.write_video`).  The thresholds are Eq. 43's on the
episode's own fault-free twin, or with ``--thresholds`` those of a thresholds file
(``schonflies calibrate``; design ``eq42``, refused unless made for this controller with
its gains, this plant and these FDI parameters).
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
from gymnasium.utils import seeding

from baselines.engine.loop import run_vector
from baselines.engine.policies import Policy
from baselines.suites.benchmark import SuiteEpisode
from controllers.fdi import TDEResidual, calibrate_thresholds
from controllers.fdi_thresholds import Detector, gains_sha256
from controllers.registry import make_controller
from schonflies_env.envs.animate import RENDER_FPS, frame_every, video_path, write_video
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O
from schonflies_env.task.episode import FL_TERM, FL_TRUNC, EpisodeBatch


class OnlineFDI:
    """The TDE-residual FDI online: ``alarm(obs)`` = |r_f,i| > Z_i from the warm-up on,
    with thresholds Z calibrated on a fault-free run (see :func:`calibrated_fdi`)."""

    def __init__(self, residual: Any, thresholds: np.ndarray) -> None:
        self.residual = residual
        self.thresholds = np.asarray(thresholds, float)
        self.state = residual.initial_state(1)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        _, rf = self.residual.update(np.asarray(obs, float)[None, :O.OBS_DIM], self.state)
        if obs[O.TIME] < self.residual.params.warmup:
            return np.zeros(4, bool)
        return np.abs(rf[0]) > self.thresholds


def _episode(core: Any, spec: Any, seed: int) -> SuiteEpisode:
    """What a single env of ``core``'s configuration plays from the scenario ``spec`` reset
    with ``seed``, as a suite episode of the engine: the scenario it draws, with the noise
    seed it draws as the scenario's own, so the vector env's reset plays the same."""
    rng, _ = seeding.np_random(seed)
    (sc,), (noise,) = core.draw([spec], [rng])
    return SuiteEpisode(id=sc.name, split="animate", family="animate",
                        kind="+".join(sorted({f.kind for f in sc.faults})) or "none",
                        level=None, magnitude=None, onset=None, path="animate",
                        track="recoverable", seed=int(seed),
                        scenario=dataclasses.replace(sc, seed=int(noise)), feasibility={})


class _Steps:
    """A meter of :func:`baselines.engine.loop.run_vector` that acts once per agent step
    of its one episode (:meth:`step`, after the step's last control period, before the
    row restarts): with a base, the batch's meters run every period of the step."""

    def __init__(self, core: Any) -> None:
        self.core, self.steps = core, 0
        self.limit = core.max_episode_steps  # gym.make's time limit, if any

    def __call__(self, batch: EpisodeBatch, periods: int) -> None:
        ended = bool(batch.flags[0, FL_TERM] or batch.flags[0, FL_TRUNC])
        if int(batch.k[0]) % self.core.agent_period and not ended:
            return
        self.steps += 1
        self.step(batch, ended or (self.limit is not None and self.steps >= self.limit))

    def step(self, batch: EpisodeBatch, done: bool) -> None:
        raise NotImplementedError


class _Residuals(_Steps):
    """The TDE residual r_f of every sample of the episode (the reset's, then each step's)."""

    def __init__(self, core: Any, batch: EpisodeBatch, residual: TDEResidual) -> None:
        super().__init__(core)
        self.residual, self.mem = residual, residual.initial_state(1)
        self.ts, self.rfs = [batch.obs[0, O.TIME]], [np.zeros(4)]
        residual.update(batch.obs[:1, :O.OBS_DIM].copy(), self.mem)

    def step(self, batch: EpisodeBatch, done: bool) -> None:
        _, rf = self.residual.update(batch.obs[:1, :O.OBS_DIM].copy(), self.mem)
        self.ts.append(batch.obs[0, O.TIME])
        self.rfs.append(rf[0])


class _Frames(_Steps):
    """The episode's frames: the reset's, every ``every``-th step's and the last, each
    with the FDI's flags of its step and each actuator's first alarm time (``alarm`` is
    called every step: the FDI's memory sees every sample)."""

    def __init__(self, core: Any, every: int, alarm: OnlineFDI | None) -> None:
        super().__init__(core)
        self.every, self.alarm = every, alarm
        self.since = np.full(4, np.nan)
        self.frames = [core.render(0)]
        self.draw_s = 0.0

    def step(self, batch: EpisodeBatch, done: bool) -> None:
        flags = None
        if self.alarm is not None:
            flags = np.asarray(self.alarm(batch.obs[0].copy()), bool)
            self.since[flags & np.isnan(self.since)] = self.steps * self.core.dt
        if self.steps % self.every == 0 or done:
            t0 = time.perf_counter()
            self.frames.append(self.core.render(0, flags, None if flags is None
                                                else self.since))
            self.draw_s += time.perf_counter() - t0


def run_episode(env: gym.Env, controller: str, spec: Any, seed: int,
                meter: Callable[[Any, EpisodeBatch], _Steps]) -> _Steps:
    """The episode ``env`` (a single env made by ``gym.make``: its id's arguments and
    time limit) would play with ``controller`` from the scenario ``spec`` reset with
    ``seed``, run on the engine's episode loop (:func:`baselines.engine.loop.run_vector`,
    a vector env of one) with ``meter(core, batch)`` measuring it; returns the meter."""
    core = env.unwrapped.core  # type: ignore[attr-defined]
    kw = core.config.as_kwargs()
    for k in ("scenario", "trajectory", "fidelity"):  # the episode's and run_vector's own
        del kw[k]
    kw["max_episode_steps"] = getattr(env.spec, "max_episode_steps", None)
    ctrl = make_controller(controller, nominal=core.nominal, sim=core.sim)
    envs: list[Any] = []
    made: list[_Steps] = []

    def make(batch: EpisodeBatch) -> _Steps:
        made.append(meter(envs[0].core, batch))
        return made[-1]

    run_vector(Policy(controller, controller, "python", ctrl, kw), [_episode(core, spec, seed)],
               core.trajectory, task=False, fidelity=core.config.fidelity, meters=[make],
               on_env=envs.append)
    return made[0]


def calibrated_fdi(env: gym.Env, controller: str, scenario: Scenario,
                   seed: int) -> OnlineFDI:
    """An :class:`OnlineFDI` whose thresholds come from one run of ``controller`` on
    ``scenario`` without its faults (same plant, same noise seed), as Eq. 43 prescribes
    (``env``: the single env whose configuration it runs in, :func:`run_episode`)."""
    core = env.unwrapped.core  # type: ignore[attr-defined]
    nofault = dataclasses.replace(scenario, faults=(), name=scenario.name + "_nofault")
    run = run_episode(env, controller, nofault, seed, lambda c, b: _Residuals(
        c, b, TDEResidual(nominal=core.nominal, sim=core.sim)))
    assert isinstance(run, _Residuals)
    z = calibrate_thresholds(np.asarray(run.ts), np.asarray(run.rfs), run.residual.params)
    return OnlineFDI(TDEResidual(nominal=core.nominal, sim=core.sim), z)


def file_fdi(env: gym.Env, controller: str, path: str) -> OnlineFDI:
    """An :class:`OnlineFDI` with the thresholds of a thresholds file: the ``eq42`` design
    (|r_f| against Z, the residual this animation draws), made for ``controller`` with its
    gains, the env's plant and the default FDI parameters.

    :raises controllers.fdi_thresholds.ThresholdsError: another design or use (a ValueError).
    """
    core = env.unwrapped.core  # type: ignore[attr-defined]
    fid = core.config.fidelity
    det = Detector.from_file(path, design="eq42", controller=controller,
                             gains_sha256=gains_sha256(make_controller(controller)),
                             plant=fid if isinstance(fid, str) else None)
    return OnlineFDI(TDEResidual(nominal=core.nominal, sim=core.sim), det.thresholds)


def record(env: gym.Env, controller: str, path: str, seed: int, every: int | None = None,
           fps: float = RENDER_FPS, speed: float = 1.0,
           alarm: OnlineFDI | None = None) -> dict[str, Any]:
    """:func:`schonflies_env.envs.animate.record_episode`'s video and summary of the
    episode ``env`` plays with ``controller`` reset with ``seed``, run on the engine's
    episode loop (:func:`run_episode`)."""
    out = video_path(path)
    core = env.unwrapped.core  # type: ignore[attr-defined]
    every = frame_every(fps, speed, core.dt) if every is None else int(every)
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    t0 = time.perf_counter()
    run = run_episode(env, controller, core.scenario_specs[0], seed,
                      lambda c, b: _Frames(c, every, alarm))
    assert isinstance(run, _Frames)
    sim_s = time.perf_counter() - t0 - run.draw_s
    encode = write_video(run.frames, out, fps)
    return {"frames": len(run.frames), "steps": run.steps, "every": every, "fps": fps,
            "speed": speed, "simulate_s": sim_s, "draw_s": run.draw_s, "encode_s": encode,
            "path": str(out)}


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
    ap.add_argument("--thresholds", default=None, metavar="FILE",
                    help="the FDI's thresholds from a thresholds file (schonflies calibrate, "
                    "design eq42) instead of the episode's fault-free twin")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    import schonflies_env  # noqa: F401  (registers the ids)

    def make_env(scenario: Any) -> gym.Env:
        return gym.make(args.env_id, scenario=scenario, render_mode="rgb_array")

    try:
        env = make_env(args.scenario)
        video_path(args.out)  # a wrong suffix fails before anything runs
        alarm = None
        if args.thresholds and not args.no_fdi:
            alarm = file_fdi(env, args.controller, args.thresholds)
        elif not args.no_fdi:
            env.reset(seed=args.seed)  # the scenario the episode draws (a reset steps nothing)
            alarm = calibrated_fdi(env, args.controller, env.unwrapped.scenario, args.seed)
        out = record(env, args.controller, args.out, args.seed, every=args.every,
                     fps=args.fps, speed=args.speed, alarm=alarm)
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
