"""Frame cost of the episode renderer and wall time of the animation CLI.

    python benchmarks/bench_render.py           # 200 frames, then the paper GIF via the CLI
    python benchmarks/bench_render.py --quick   # 30 frames, no CLI run

Frames are drawn on a running paper-scenario episode (ANFITSM-TDE is not needed: a held
zero action still moves the robot and, after 1.5 s, shows the faults); the first frame
(which draws the static background) is reported apart.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import schonflies_env  # noqa: F401


def frame_ms(n: int) -> tuple[float, float]:
    """(first frame ms, median ms of the next n frames) on the paper scenario."""
    env = gym.make("SchonfliesFTC-v0", render_mode="rgb_array", max_episode_steps=-1)
    env.reset(seed=0)
    core = env.unwrapped.core
    t0 = time.perf_counter()
    core.render(0)
    first = 1e3 * (time.perf_counter() - t0)
    times = []
    for j in range(n):
        env.step(np.zeros(4, dtype=np.float32))
        t0 = time.perf_counter()
        core.render(0, np.array([j % 2 == 0, False, True, False]))
        times.append(1e3 * (time.perf_counter() - t0))
    return first, float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    first, med = frame_ms(30 if args.quick else 200)
    print(f"frame: first {first:.0f} ms (static background), then median {med:.1f} ms "
          f"(target <= 50 ms)")
    if args.quick:
        return
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "paper.gif"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "baselines.animate", "--controller",
                        "anfitsm", "--scenario", "paper", "--out", str(out)], check=True)
        print(f"CLI paper GIF: {time.perf_counter() - t0:.1f} s wall (target <= 30 s), "
              f"{out.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
