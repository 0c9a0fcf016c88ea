"""train.py end to end: a loadable model with its config, checkpoints, and --resume after
SIGKILL continues the timestep counter from the newest loadable checkpoint."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from support import config_section

from baselines.rl.agents import ALGOS, make_env
from baselines.rl.ship import ship
from controllers import registry

ROOT = Path(__file__).resolve().parents[2]
TRAIN = ROOT / "train.py"
# A 0.4 s reference (2,000 control periods, 200 agent steps at k = 10): test-sized.
SHORT_TRAJECTORY = {"motion_time": 0.3, "dwell_start": 0.05, "dwell_end": 0.05}


def tiny_config(path: Path) -> Path:
    """The default config's SAC section on a short reference with a small network."""
    sec = config_section("sac", SHORT_TRAJECTORY)
    sec.update(n_envs=1, learning_starts=100, batch_size=64, buffer_size=10_000,
               eval_freq=1_000, eval_scenarios=1, checkpoint_freq=250)
    sec["policy_kwargs"]["net_arch"] = [16, 16]
    path.write_text(yaml.safe_dump({"sac": sec}))
    return path


def run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(TRAIN), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, **kw)


@pytest.mark.slow
def test_default_command_writes_a_loadable_model(tmp_path: Path) -> None:
    """docs/rl.md's example command, on the default config, with a test-sized budget."""
    out = tmp_path / "run"
    p = run(["--algo", "sac", "--base", "anfitsm", "--timesteps", "2000", "--seed", "0",
             "--out", str(out), "--no-progress"])
    assert p.returncode == 0, p.stderr[-3000:]
    meta = json.loads((out / "run.json").read_text())
    assert meta["algo"] == "sac" and meta["base"] == "anfitsm" and meta["seed"] == 0
    assert meta["timesteps_done"] == 2000
    assert meta["env_kwargs"]["scenario"] == "suite-train-recoverable"  # the recipe
    assert meta["env_kwargs"]["injection"] == "acceleration"  # its anfitsm entry
    assert len(meta["base_itae"]) == 60
    # the base's every gain as trained, pinned (a tuning of any gain, loop gains included,
    # does not move the agent's base)
    pins = meta["env_kwargs"]["base_gains"]
    assert pins == registry.gain_vector("anfitsm")
    assert registry.spec("anfitsm").stored().items() <= pins.items() and "m_bar" in pins
    assert re.fullmatch(r"[0-9a-f]{40}", meta["git"]["commit"] or "")
    model = ALGOS["sac"].load(out / "model.zip", device="cpu")
    assert model.num_timesteps == 2000
    env = make_env("anfitsm", {**meta["env_kwargs"], "scenario": "random"})
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4,) and np.isfinite(action).all()
    assert (out / "evaluations.csv").is_file() and (out / "best_model.zip").is_file()


def test_untrained_agent_is_its_base(tmp_path: Path) -> None:
    """residual_init: the deterministic action of the fresh agent is exactly zero."""
    cfg = tiny_config(tmp_path / "tiny.yml")
    out = tmp_path / "run"
    p = run(["--algo", "sac", "--base", "ctc", "--timesteps", "1", "--config", str(cfg),
             "--out", str(out), "--no-progress"])
    assert p.returncode == 0, p.stderr[-3000:]
    model = ALGOS["sac"].load(out / "model.zip", device="cpu")
    env = make_env("ctc", {"trajectory": SHORT_TRAJECTORY, "scenario": "random"})
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        a, _ = model.predict(obs, deterministic=True)
        assert np.array_equal(a, np.zeros(4, dtype=a.dtype))
        obs, *_ = env.step(a)


@pytest.mark.slow
def test_resume_after_sigkill_continues_the_counter(tmp_path: Path) -> None:
    cfg = tiny_config(tmp_path / "tiny.yml")
    out = tmp_path / "run"
    ckpt = out / "checkpoints"
    cmd = [sys.executable, str(TRAIN), "--algo", "sac", "--base", "anfitsm", "--timesteps",
           "100000", "--config", str(cfg), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        t0 = time.monotonic()
        # Two buffers on disk: the first checkpoint is complete (SB3 writes them in turn),
        # the kill may cut the second one short.
        while len(list(ckpt.glob("model_replay_buffer_*_steps.pkl"))) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-3000:]
            assert time.monotonic() - t0 < 120, "no checkpoint after 120 s"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "model.zip").exists()
    steps = sorted(int(re.search(r"_(\d+)_steps", p.name).group(1))
                   for p in ckpt.glob("model_replay_buffer_*_steps.pkl"))
    assert len(steps) >= 2 and steps[0] >= 250
    # A checkpoint cut short by the kill (or any broken newer one) must be skipped.
    (ckpt / "model_999999_steps.zip").write_bytes(b"PK\x03\x04 truncated")
    (ckpt / "model_replay_buffer_999999_steps.pkl").write_bytes(b"\x80\x05 truncated")
    # The newest checkpoint whose model and buffer load (the last buffer may be partial).
    target = steps[-1] + 300
    p = run(["--algo", "sac", "--base", "anfitsm", "--out", str(out), "--resume",
             "--timesteps", str(target), "--no-progress"])
    assert p.returncode == 0, p.stderr[-3000:]
    m = re.search(r"resumed .* at (\d+) timesteps \(replay buffer (\d+) transitions\)", p.stdout)
    assert m, p.stdout
    resumed, buffer = int(m.group(1)), int(m.group(2))
    assert resumed in steps and resumed >= steps[-2]
    # One env: every transition so far is in the buffer but the checkpoint step's own,
    # which SB3 stores after the callbacks (CheckpointCallback) have run.
    assert buffer == resumed - 1
    model = ALGOS["sac"].load(out / "model.zip", device="cpu")
    assert model.num_timesteps == target
    meta = json.loads((out / "run.json").read_text())
    assert meta["segments"][-1]["start"] == resumed
    assert meta["segments"][-1]["end"] == target
    # The validation history carries over: no second evaluation at step 0 after resuming.
    evals = [int(r.split(",")[0]) for r in
             (out / "evaluations.csv").read_text().splitlines()[1:]]
    assert evals[0] == 0 and all(a < b for a, b in zip(evals, evals[1:], strict=False))


def test_bad_input_is_refused(tmp_path: Path) -> None:
    cfg = tiny_config(tmp_path / "tiny.yml")
    p = run(["--algo", "sac", "--base", "ctc", "--seed", "1000000", "--timesteps", "10",
             "--config", str(cfg), "--out", str(tmp_path / "a"), "--no-progress"])
    assert p.returncode != 0 and "reserved" in p.stderr
    p = run(["--algo", "sac", "--base", "ctc", "--timesteps", "10", "--config", str(cfg),
             "--env-kwargs", "scenario=paper", "--out", str(tmp_path / "b"), "--no-progress"])
    assert p.returncode != 0 and "random" in p.stderr
    p = run(["--algo", "sac", "--base", "ctc", "--out", str(tmp_path / "c"), "--resume"])
    assert p.returncode != 0 and "no run" in p.stderr


@pytest.mark.parametrize("algo", ["td3", "tqc", "ppo"])
def test_other_algorithms_run(tmp_path: Path, algo: str) -> None:
    sec = config_section(algo, SHORT_TRAJECTORY)
    sec.update(n_envs=2, eval_freq=10_000, eval_scenarios=1, checkpoint_freq=10_000)
    if algo == "ppo":
        sec.update(n_steps=64, batch_size=64, n_epochs=1)
    else:
        sec.update(learning_starts=50, batch_size=32)
    sec["policy_kwargs"]["net_arch"] = [16, 16]
    cfg = tmp_path / "c.yml"
    cfg.write_text(yaml.safe_dump({algo: sec}))
    out = tmp_path / "run"
    p = run(["--algo", algo, "--base", "smc", "--timesteps", "256", "--config", str(cfg),
             "--out", str(out), "--no-progress"])
    assert p.returncode == 0, p.stderr[-3000:]
    model = ALGOS[algo].load(out / "model.zip", device="cpu")
    assert model.num_timesteps >= 256
    # shipped (baselines.rl.ship): smaller, the same actions, the same run metadata
    shipped = ship(out, tmp_path / "shipped")
    assert shipped.stat().st_size < 0.8 * (out / "model.zip").stat().st_size
    slim = ALGOS[algo].load(shipped, device="cpu")
    env = make_env("smc", {"trajectory": SHORT_TRAJECTORY, "scenario": "random"})
    obs, _ = env.reset(seed=5)
    for _ in range(10):
        a, _ = model.predict(obs, deterministic=True)
        b, _ = slim.predict(obs, deterministic=True)
        assert np.array_equal(a, b)
        obs, *_ = env.step(a)
    # --which best: the validation's best checkpoint (here the initial evaluation's)
    best = ship(out, tmp_path / "best", which="best")
    meta = json.loads((tmp_path / "best" / "run.json").read_text())
    assert meta["shipped_model"]["file"] == "best_model.zip"
    assert meta["shipped_model"]["timesteps"] == 0  # the only evaluation: the initial one
    ref = ALGOS[algo].load(out / "best_model.zip", device="cpu")
    got = ALGOS[algo].load(best, device="cpu")
    assert np.array_equal(ref.predict(obs, deterministic=True)[0],
                          got.predict(obs, deterministic=True)[0])
    meta = json.loads((out / "run.json").read_text())
    assert json.loads((tmp_path / "shipped" / "run.json").read_text()) == {
        **meta, "config_file": Path(meta["config_file"]).name, "shipped_from": "run"}
