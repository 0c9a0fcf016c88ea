"""Episode animations: :func:`record_episode` writes a GIF or MP4 of one episode of any
policy given to it (the layer above builds the policy; the env layer never imports the
controllers), :func:`write_video` encodes frames drawn elsewhere; the command

    python -m baselines.animate --controller anfitsm --scenario paper --out paper.gif

does so for a registered controller with the FDI's flags (:mod:`baselines.animate`).

Playback speed: ``metadata["render_fps"]`` = 30 frames per second of video, and by default
one frame per 1/30 s of *simulated* time (``every = round(speed / (fps · dt))`` steps,
167 steps at k = 1, dt = 0.2 ms), i.e. real time (``speed`` = 1); ``speed`` = 0.25 is 4x
slow motion.  The 3.5 s paper episode is 105 frames at 1x.

Needs the ``anim`` extra (``pip install "schonflies-ftc[anim]"``: imageio with pillow for GIF,
imageio-ffmpeg for MP4).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

RENDER_FPS = 30

Alarm = Callable[[np.ndarray, dict], np.ndarray]
"""``alarm(obs, info) -> (4,) bool``: called after every step with its observation/info."""


def act(policy: Any, obs: np.ndarray, state: Any, start: bool) -> tuple[np.ndarray, Any]:
    if hasattr(policy, "predict"):
        a, state = policy.predict(obs[None], state=state, episode_start=np.array([start]))
        return np.asarray(a).reshape(-1), state
    return np.asarray(policy(obs)), state


def frame_every(fps: float, speed: float, dt: float) -> int:
    """Steps between frames for ``speed`` x real time at ``fps`` (at least 1)."""
    return max(1, round(speed / (fps * dt)))


def video_path(path: str | Path) -> Path:
    """``path`` as a video file this module writes (``.gif`` or ``.mp4``; ValueError
    otherwise, before anything is simulated)."""
    path = Path(path)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise ValueError(f"write a .gif or .mp4, got {path.name!r}")
    return path


def write_video(frames: list[np.ndarray], path: str | Path, fps: float = RENDER_FPS) -> float:
    """Write ``frames`` to ``path`` (``.gif``: pillow; ``.mp4``: ffmpeg) at ``fps``;
    returns the seconds spent encoding."""
    import imageio.v2 as imageio

    path = video_path(path)
    t0 = time.perf_counter()
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    else:
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7) as w:
            for f in frames:
                w.append_data(f)
    return time.perf_counter() - t0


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
    path = video_path(path)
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
        action, state = act(policy, obs, state, start)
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
    encode = write_video(frames, path, fps)
    return {"frames": len(frames), "steps": steps, "every": every, "fps": fps, "speed": speed,
            "simulate_s": t_sim, "draw_s": t_draw, "encode_s": encode, "path": str(path)}


__all__ = ["RENDER_FPS", "Alarm", "act", "frame_every", "record_episode", "video_path",
           "write_video"]
