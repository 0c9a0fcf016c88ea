"""What RL users reach for: the Zoo reads the project's configs, TensorBoard logging,
--help shows the defaults, --no-initial-eval, the suite objective with its normalisation."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from baselines.rl.train import parse_args

ROOT = Path(__file__).resolve().parents[2]
SHORT = {"motion_time": 0.3, "dwell_start": 0.05, "dwell_end": 0.05}


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 not installed")
@pytest.mark.parametrize("env_id", ["SchonfliesFTC-Residual-CTC-v0",
                                    "SchonfliesFTC-Residual-ANFITSM-v0"])
def test_zoo_trains_from_the_project_config(tmp_path: Path, env_id: str) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id,
         "--gym-packages", "schonflies_env", "-conf",
         str(ROOT / "baselines" / "rl" / "configs" / "ppo.yml"), "-n", "2000",
         "--log-folder", str(tmp_path), "--eval-freq", "-1",
         "-params", "n_envs:2", "n_steps:512", "batch_size:256"],
        cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert list((tmp_path / "ppo").glob(f"{env_id}_*/{env_id}.zip"))


def test_zoo_configs_are_keyed_by_registered_ids() -> None:
    import schonflies_env

    for algo in ("ppo", "sac"):
        doc = yaml.safe_load((ROOT / "baselines" / "rl" / "configs" / f"{algo}.yml").read_text())
        assert set(doc) <= set(schonflies_env.VARIANTS), algo
        for sec in doc.values():
            assert isinstance(sec["policy_kwargs"], str) and "ResidualFeatures" in \
                sec["policy_kwargs"]


def test_help_shows_the_defaults(capsys) -> None:
    with pytest.raises(SystemExit):
        parse_args(["--help"])
    text = capsys.readouterr().out
    assert "(default: ppo)" in text and "(default: ctc)" in text
    assert "--no-initial-eval" in text and "--tensorboard-log" in text


def test_tensorboard_and_suite_objective(tmp_path: Path) -> None:
    """A tiny PPO run on the suite's recoverable train split with the base-ITAE
    normalisation, no step-0 evaluation, TensorBoard event files written."""
    doc = yaml.safe_load((ROOT / "baselines" / "rl" / "configs" / "residual.yml").read_text())
    sec = doc["ppo"]
    sec.update(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, eval_freq=100_000,
               eval_scenarios=1, checkpoint_freq=100_000, reward_normalisation="base_itae")
    sec["policy_kwargs"]["net_arch"] = [16, 16]
    sec["env_kwargs"]["scenario"] = "suite-train-recoverable"
    cfg = tmp_path / "c.yml"
    cfg.write_text(yaml.safe_dump({"ppo": sec}))
    out, tb = tmp_path / "run", tmp_path / "tb"
    p = subprocess.run([sys.executable, str(ROOT / "train.py"), "--base", "ctc",
                        "--timesteps", "128", "--config", str(cfg), "--out", str(out),
                        "--no-progress", "--no-initial-eval", "--tensorboard-log", str(tb)],
                       cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    events = list(tb.rglob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0
    assert not (out / "evaluations.csv").exists()  # no step-0 validation
    meta = json.loads((out / "run.json").read_text())
    assert len(meta["base_itae"]) == 60 and all(v > 0 for v in meta["base_itae"].values())
