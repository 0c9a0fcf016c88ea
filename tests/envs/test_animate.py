"""Animations: the fast renderer's frames, record_episode's frame skip and playback speed,
the FDI flags passed in, and 'human' refused with a clear message."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from support import PD

import schonflies_env  # noqa: F401
from schonflies_env.envs.animate import frame_every, record_episode
from schonflies_env.envs.env import SchonfliesFTCEnv
from schonflies_env.task.trajectory import TrajectoryConfig

SHORT = TrajectoryConfig(motion_time=0.2, dwell_start=0.05, dwell_end=0.05)  # 0.3 s
BIAS = {"name": "bias-a2", "faults": [{"actuator": 2, "kind": "bias", "onset": 0.1,
                                       "magnitude": 2.0}]}


def pd(obs: np.ndarray) -> np.ndarray:
    """The shared PD policy as a plain callable (record_episode's simplest policy)."""
    return PD().predict(obs)[0].astype(np.float32)


def test_record_episode_writes_a_gif_at_the_documented_speed(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    env = gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=SHORT,
                   render_mode="rgb_array")
    assert env.metadata["render_fps"] == 30
    assert frame_every(30, 1.0, env.unwrapped.dt) == 167  # 1/30 s of simulated time
    alarms = np.zeros((1500, 4), bool)
    alarms[600:, 1] = True  # "the FDI" flags a2 at 0.12 s
    out = record_episode(env, pd, tmp_path / "ep.gif", alarm=alarms, seed=0)
    assert out["steps"] == 1500 and out["every"] == 167
    assert out["frames"] == 1 + 1500 // 167 + 1  # the first, every 167th and the last
    frames = imageio.mimread(tmp_path / "ep.gif")
    assert len(frames) == out["frames"] and frames[0].shape[:2] == (480, 640)
    assert 1e3 * out["draw_s"] / (out["frames"] - 1) < 200  # generous: CI machines vary
    fast = record_episode(env, pd, tmp_path / "slow.gif", speed=0.5, seed=0)
    assert fast["every"] == 83


def test_alarm_times_are_the_steps_not_the_frames(tmp_path):
    """Two alarms between the same two frames keep their own times (steps 600 and 650 of
    0.2 ms; frames every 167 steps)."""
    pytest.importorskip("imageio.v2")
    env = gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=SHORT,
                   render_mode="rgb_array")
    alarms = np.zeros((1500, 4), bool)
    alarms[599:, 1] = True  # flags of step 600 (index 599: the 600th step)
    alarms[649:660, 3] = True  # a short alarm that no frame shows
    record_episode(env, pd, tmp_path / "ep.gif", alarm=alarms, seed=0)
    r = env.unwrapped.core._fig  # noqa: SLF001  (the renderer's artists)
    assert "FDI 0.120s" in r.status[1].get_text()
    assert "FDI 0.130s" in r.status[3].get_text()
    assert "FDI" not in r.status[0].get_text()


def test_frames_show_the_faulty_arm_and_the_flag():
    env = gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=SHORT,
                   render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    core = env.unwrapped.core
    before = core.render(0)
    for _ in range(700):  # past the onset at 0.1 s
        obs, *_ = env.step(pd(obs))
    healthy = core.render(0)
    flagged = core.render(0, np.array([False, True, False, False]))
    r = core._fig  # noqa: SLF001  (the renderer's artists)
    assert r.halo[1].get_visible() and not r.halo[0].get_visible()
    assert r.star[1].get_visible() and "FAULT" in r.status[1].get_text()
    assert "FDI" in r.status[1].get_text() and "ok" in r.status[0].get_text()
    assert before.shape == healthy.shape == (480, 640, 3)
    gold = (flagged[..., 0] > 200) & (flagged[..., 1] > 180) & (flagged[..., 2] < 60)
    assert gold.sum() > gold.size * 1e-4 > (((healthy[..., 0] > 200) & (healthy[..., 1] > 180)
                                             & (healthy[..., 2] < 60)).sum()) * 1e-4 - 1


def test_human_render_mode_is_refused_clearly():
    with pytest.raises(ValueError, match="record_episode"):
        SchonfliesFTCEnv(render_mode="human")
