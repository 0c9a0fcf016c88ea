"""The animation command runs its episode on the engine's vector loop and draws exactly what
the env layer's record_episode draws of the same episode on the single env."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import schonflies_env  # noqa: F401  (registers the ids)
from baselines import animate as A
from controllers.registry import make_controller
from schonflies_env.envs import animate as EA
from schonflies_env.task.trajectory import TrajectoryConfig

SHORT = TrajectoryConfig(motion_time=0.2, dwell_start=0.05, dwell_end=0.05)  # 0.3 s
BIAS = {"name": "bias-a2", "faults": [{"actuator": 2, "kind": "bias", "onset": 0.1,
                                       "magnitude": 2.0}]}


def test_frames_on_the_vector_loop_are_the_single_envs(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("imageio.v2")
    got: dict[str, list[np.ndarray]] = {}

    def keep(name: str):
        def write(frames, path, fps=30):
            got[name] = list(frames)
            return 0.0
        return write

    monkeypatch.setattr(EA, "write_video", keep("single"))
    monkeypatch.setattr(A, "write_video", keep("loop"))

    def env() -> gym.Env:
        return gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=SHORT,
                        render_mode="rgb_array")

    single = env()
    ref = EA.record_episode(single, make_controller("ctc", nominal=single.unwrapped.nominal,
                                                    sim=single.unwrapped.sim),
                            tmp_path / "a.gif", every=400, seed=3)
    out = A.record(env(), "ctc", str(tmp_path / "b.gif"), 3, every=400)
    assert (out["steps"], out["frames"]) == (ref["steps"], ref["frames"]) == (1500, 5)
    assert all(np.array_equal(a, b) for a, b in zip(got["single"], got["loop"], strict=True))
