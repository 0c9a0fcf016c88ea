"""One environment configuration (schonflies_env/envs/config.py): the three constructors
take exactly EnvConfig's fields, refuse an unknown keyword by name, refuse a bad value once
(in EnvConfig, with the error they always gave), and an env built from ``env.config`` is the
same env (same episode, bit for bit)."""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import pickle
import re

import gymnasium as gym
import numpy as np
import pytest
from support import SHORT, TINY

import schonflies_env
from schonflies_env.envs.config import EnvConfig
from schonflies_env.envs.core import EnvCore
from schonflies_env.envs.env import SchonfliesFTCEnv
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv
from schonflies_env.robot.errors import ScenarioError

CLASSES = {EnvCore: ("n", "config", "parallel"),
           SchonfliesFTCEnv: ("config", "render_mode"),
           SchonfliesFTCVectorEnv: ("num_envs", "config", "render_mode", "parallel")}
"""Each class's own parameters (besides EnvConfig's fields)."""
BEFORE = {"scenario", "error_bound", "reward_scale", "nominal", "sim", "trajectory", "base",
          "agent_period", "residual_scale", "effort_weight", "max_episode_steps", "injection",
          "fidelity", "residual_filter", "base_gains"}
"""The keywords all three constructors took before EnvConfig (none may be lost)."""


def _build(cls: type, *args, **kwargs):
    return cls(1, *args, **kwargs) if cls is EnvCore else cls(*args, **kwargs)


def test_every_class_takes_exactly_the_config_fields() -> None:
    fields = EnvConfig.field_names()
    assert set(fields) == BEFORE
    for cls, own in CLASSES.items():
        params = inspect.signature(cls).parameters
        keyword_only = [p for p, v in params.items() if v.kind is v.KEYWORD_ONLY]
        assert [p for p in keyword_only if p not in own] == list(fields), cls
        assert set(params) == set(fields) | set(own), cls
        for f in dataclasses.fields(EnvConfig):  # the defaults shown are the config's
            assert params[f.name].default is f.default or params[f.name].default == f.default
    # and they are what the constructors accept: every field given explicitly
    cfg = EnvConfig(trajectory=TINY, base="ctc", agent_period=3, reward_scale=2.0)
    for cls in CLASSES:
        assert _build(cls, **cfg.as_kwargs()).config == cfg, cls


def test_make_and_make_vec_pass_their_kwargs_into_the_config() -> None:
    env = gym.make("SchonfliesFTC-v0", scenario="random", trajectory=TINY, effort_weight=0.5)
    assert env.unwrapped.config == EnvConfig(scenario="random", trajectory=TINY,
                                             effort_weight=0.5)
    assert env.unwrapped.spec.kwargs == {"scenario": "random", "trajectory": TINY,
                                         "effort_weight": 0.5}  # what make was given
    venv = gym.make_vec("SchonfliesFTC-Residual-CTC-v0", num_envs=2, trajectory=TINY,
                        vectorization_mode="vector_entry_point")
    kwargs = schonflies_env.VARIANTS["SchonfliesFTC-Residual-CTC-v0"]["kwargs"]
    assert venv.unwrapped.config == EnvConfig(
        **kwargs, trajectory=TINY,
        max_episode_steps=schonflies_env.VARIANTS["SchonfliesFTC-Residual-CTC-v0"][
            "max_episode_steps"])
    assert venv.get_attr("config") == (venv.config, venv.config)  # shared, not per env


@pytest.mark.parametrize("call", [
    lambda: EnvConfig.from_kwargs({"rewrd_scale": 2.0}),
    lambda: SchonfliesFTCEnv(rewrd_scale=2.0),
    lambda: SchonfliesFTCVectorEnv(2, rewrd_scale=2.0),
    lambda: EnvCore(1, rewrd_scale=2.0),
    lambda: gym.make("SchonfliesFTC-v0", rewrd_scale=2.0),
    lambda: gym.make_vec("SchonfliesFTC-v0", num_envs=2, rewrd_scale=2.0,
                         vectorization_mode="vector_entry_point"),
], ids=["from_kwargs", "env", "vector_env", "core", "make", "make_vec"])
def test_an_unknown_keyword_is_a_type_error_naming_it(call) -> None:
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'rewrd_scale' "
                                        r"\(did you mean 'reward_scale'\?\); it takes"):
        call()


def test_a_config_of_the_wrong_type_is_refused() -> None:
    with pytest.raises(TypeError, match="config must be an EnvConfig or None, got dict"):
        SchonfliesFTCEnv({"scenario": "paper"})  # type: ignore[arg-type]


# the errors (type, message) the constructors gave for these before EnvConfig existed
BAD = [({"error_bound": -1}, ValueError, "error_bound must lie in (0, 3.14159], got -1.0"),
       ({"error_bound": True}, ValueError, "error_bound must be a real number, got True (bool)"),
       ({"reward_scale": np.nan}, ValueError, "reward_scale must be a finite number, got nan"),
       ({"effort_weight": 1j}, ValueError,
        "effort_weight must be a real number, got 1j (complex)"),
       ({"max_episode_steps": 2.5}, ValueError,
        "max_episode_steps must be an integer, got 2.5 (float)"),
       ({"sim": {"tau_max": 30}}, TypeError, "sim must be a SimConfig or None, got dict"),
       ({"base": 3}, TypeError, "base must be a controller name, 'none' or a controller with "
                                "predict, initial_state and default_residual_scale, got int"),
       ({"scenario": 5}, ScenarioError, "a scenario is a name (paper, paper_nofault, "
                                        "paper_noisy, nominal, random), a JSON file path, a "
                                        "dict or a Scenario, got int"),
       ({"base_gains": {"k": 1.0}}, ValueError, "base_gains needs a base controller given by "
                                                "name (an instance carries its own gains; "
                                                "base='none' has none)")]


@pytest.mark.parametrize(("kw", "error", "message"), BAD, ids=[str(b[0]) for b in BAD])
def test_a_bad_value_is_refused_once_with_the_same_error(kw, error, message, monkeypatch) -> None:
    calls = []
    post_init = EnvConfig.__post_init__

    def counted(self: EnvConfig) -> None:
        calls.append(1)
        post_init(self)

    monkeypatch.setattr(EnvConfig, "__post_init__", counted)
    for build in (lambda: EnvConfig(**kw), lambda: SchonfliesFTCEnv(**kw),
                  lambda: SchonfliesFTCVectorEnv(2, **kw)):
        calls.clear()
        with pytest.raises(error, match=f"^{re.escape(message)}$") as err:
            build()
        assert type(err.value) is error
        assert calls == [1]  # validated once, by EnvConfig
        assert any(e.name == "__post_init__" and e.path.name == "config.py"
                   for e in err.traceback)  # raised inside EnvConfig's check


def test_a_valid_environment_validates_its_config_once(monkeypatch) -> None:
    calls = []
    post_init = EnvConfig.__post_init__
    monkeypatch.setattr(EnvConfig, "__post_init__",
                        lambda self: (calls.append(1), post_init(self))[1])
    SchonfliesFTCEnv(trajectory=TINY)
    SchonfliesFTCVectorEnv(2, trajectory=TINY)
    assert calls == [1, 1]
    cfg = EnvConfig(trajectory=TINY)
    SchonfliesFTCEnv(cfg)
    assert calls == [1, 1, 1]  # a given config is not checked again


def test_the_config_is_frozen_normalised_and_keywords_replace_its_fields() -> None:
    cfg = EnvConfig(error_bound=np.float32(0.25), max_episode_steps=np.int64(9))
    assert type(cfg.error_bound) is float and type(cfg.max_episode_steps) is int
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.reward_scale = 2.0  # type: ignore[misc]
    env = SchonfliesFTCEnv(cfg, reward_scale=3, trajectory=TINY)
    assert env.config == dataclasses.replace(cfg, reward_scale=3.0, trajectory=TINY)
    assert env.core.max_episode_steps == 9 and env.batch.reward_scale == 3.0


def _digest(env, steps: int, seed: int) -> str:
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    h.update(np.asarray(obs).tobytes())
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, rew, term, trunc, info = env.step(
            rng.uniform(-0.05, 0.05, env.action_space.shape).astype(np.float32))
        for x in (obs, rew, term, trunc, info["torque"], info["ITAE"]):
            h.update(np.asarray(x).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("kw", [{"scenario": "random"},
                                {"scenario": "random", "base": "ctc", "agent_period": 5,
                                 "residual_scale": 0.2, "reward_scale": 100,
                                 "residual_filter": 0.01, "base_gains": {"zeta": 1.0}}],
                         ids=["torque", "residual"])
def test_an_env_built_from_its_config_is_the_same_env(kw) -> None:
    env = SchonfliesFTCEnv(trajectory=SHORT, **kw)
    ref = _digest(env, 40, seed=5)
    for cfg in (env.config, pickle.loads(pickle.dumps(env.config))):
        assert cfg == env.config
        twin = SchonfliesFTCEnv(cfg)
        assert twin.config == env.config
        assert (twin.agent_period, twin.residual_scale, twin.injection) == \
            (env.agent_period, env.residual_scale, env.injection)
        assert _digest(twin, 40, seed=5) == ref
    made = gym.make("SchonfliesFTC-v0", config=env.config, max_episode_steps=-1)
    assert _digest(made, 40, seed=5) == ref
    assert _digest(SchonfliesFTCEnv(**env.config.as_kwargs()), 40, seed=5) == ref


def test_a_vector_env_built_from_its_config_is_the_same_env() -> None:
    venv = SchonfliesFTCVectorEnv(3, scenario=["random", "paper", "nominal"], trajectory=TINY,
                                  base="smc")
    ref = _digest(venv, 25, seed=2)
    twin = SchonfliesFTCVectorEnv(3, venv.config)
    assert twin.config == venv.config and twin.scenario_specs == venv.scenario_specs
    assert _digest(twin, 25, seed=2) == ref
