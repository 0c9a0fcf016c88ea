"""Adding a controller is its module plus one registry entry: a small PD controller,
registered here, runs through make_controller, the residual env, the tuning sweep, the
paper's tables and figures and ``train.py --base``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from support import PD, SHORT, PDParams, config_section

import schonflies_env  # noqa: F401  (registers the environment)
from controllers import registry
from controllers.base import Controller
from controllers.registry import ControllerSpec, make_controller, register, split_overrides
from schonflies_env import ENV_ID
from schonflies_env.robot.params import RobotParams, SimConfig

ROOT = Path(__file__).resolve().parents[2]


def build_pd(nominal: RobotParams | None = None, sim: SimConfig | None = None,
             **overrides: Any) -> PD:
    f, _ = split_overrides(PDParams, overrides)
    return PD(params=dataclasses.replace(PDParams(kp=400.0), **f), nominal=nominal, sim=sim)


@pytest.fixture
def pd():
    spec = register(ControllerSpec(name="pd", label="PD", build=build_pd, color="tab:brown",
                                   tuning={"kp": (200.0, 400.0), "kd": (10.0, 40.0)},
                                   stored=lambda: {"kp": 400.0, "kd": 20.0}))
    yield spec
    registry.unregister("pd")


def test_make_controller_and_env_base(pd) -> None:
    assert "pd" in registry.names() and registry.label("pd") == "PD"
    ctrl = make_controller("pd", kp=300.0)
    assert ctrl.params.kp == 300.0
    with pytest.raises(ValueError, match="unknown override"):
        make_controller("pd", gain=1.0)
    env = gym.make(ENV_ID, base="pd", trajectory=SHORT)
    obs, _ = env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert np.isfinite(r) and env.unwrapped.residual_scale == Controller.default_residual_scale


def test_tuning_takes_a_registered_compiled_controller() -> None:
    """A registered controller built on a compiled law is tuned by the one procedure in the
    compiled runner (a Python-only law such as PD above: tests/baselines/test_tuning.py)."""
    from baselines.tuning import procedure as tuning
    build_pid = registry.spec("pid").build

    def build_pdg(nominal=None, sim=None, **ov):
        return build_pid(nominal, sim, ki=0.0, **ov)

    register(ControllerSpec(name="pdg", label="PD + gravity", build=build_pdg,
                            tuning={"kp": (100.0, 3000.0), "kd": (1.0, 30.0)},
                            stored=lambda: {"kp": 1000.0, "kd": 10.0}))
    try:
        eps = tuning.train_episodes(quick=True)[:1]
        r = tuning.tune_one("pdg", eps, tuning.TuningParams(), population=5,
                             generations=0, seed=1)
        assert r["evaluations"] == 5 and set(r["gains"]) == {"kp", "kd"}
    finally:
        registry.unregister("pdg")


def test_tunable_gains_declare_their_scale() -> None:
    spec = ControllerSpec(name="pdl", label="PD", build=build_pd,
                          tuning={"kp": (200.0, 400.0), "kd": (0.0, 40.0, "linear")})
    assert spec.scales() == {"kp": "log", "kd": "linear"}
    assert spec.box() == {"kp": (200.0, 400.0), "kd": (0.0, 40.0)}
    with pytest.raises(ValueError, match="'kd'"):  # a log box must be > 0
        ControllerSpec(name="pdl", label="PD", build=build_pd, tuning={"kd": (0.0, 40.0)})
    with pytest.raises(ValueError, match="'kd'"):
        ControllerSpec(name="pdl", label="PD", build=build_pd,
                       tuning={"kd": (1.0, 40.0, "cubic")})


def test_paper_tables_and_figures_include_it(pd, tmp_path: Path) -> None:
    from baselines import paper

    summary = paper.run(tmp_path, names=("anfitsm", "pd"), progress=False)
    assert "pd" in summary["controllers"]
    md = (tmp_path / "results.md").read_text()
    assert "| PD |" in md
    assert json.loads((tmp_path / "results.json").read_text())["controllers"]["pd"]


def test_train_accepts_it_as_base(pd, tmp_path: Path) -> None:
    from baselines.rl import train

    sec = config_section("ppo", dataclasses.asdict(SHORT))
    sec.update(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, eval_freq=10_000,
               eval_scenarios=1)
    sec["policy_kwargs"]["net_arch"] = [8, 8]
    cfg = tmp_path / "c.yml"
    cfg.write_text(yaml.safe_dump({"ppo": sec}))
    out = tmp_path / "run"
    rc = train.main(["--algo", "ppo", "--base", "pd", "--timesteps", "64", "--config", str(cfg),
                     "--out", str(out), "--no-progress"])
    assert rc == 0
    assert json.loads((out / "run.json").read_text())["base"] == "pd"


def test_gain_vector_is_the_law_as_built_and_pins_it_whole() -> None:
    """Every law's gain vector holds the values make_controller builds it with (Jin's rho is
    its rho0), and built from its own vector the law is the same."""
    for name in registry.names():
        g = registry.gain_vector(name)
        built = make_controller(name).params
        again = make_controller(name, **g).params
        assert again == built, name
        for k, v in g.items():
            assert getattr(built, "rho0" if (name, k) == ("jin", "rho") else k) == v, (name, k)
    with pytest.raises(ValueError, match="constant rho"):
        registry.gain_vector("jin", gamma=1.0)  # what the law refuses, the vector refuses
