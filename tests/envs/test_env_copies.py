"""The env layer's reliability: copies that behave, resets that cannot half-fail, the SB3
adapter forgetting rejected seeds/options, and every bad action or argument refused."""

from __future__ import annotations

import copy
import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.vec_env import VecEnv
from support import SHORT

import schonflies_env  # noqa: F401  (registers the env)
from schonflies_env.envs.env import SchonfliesFTCEnv
from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv
from schonflies_env.robot.errors import ScenarioError

COPIES = {"pickle": lambda e: pickle.loads(pickle.dumps(e)),
          "cloudpickle": lambda e: cloudpickle.loads(cloudpickle.dumps(e)),
          "deepcopy": copy.deepcopy}


def _same(a: object, b: object) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()  # type: ignore[union-attr]
        for k in a:
            _same(a[k], b[k])  # type: ignore[index]
    elif isinstance(a, (list, tuple)) or (isinstance(a, np.ndarray) and a.dtype == object):
        assert len(a) == len(b)  # type: ignore[arg-type]
        for x, y in zip(a, b, strict=True):  # type: ignore[call-overload]
            _same(x, y)
    else:
        np.testing.assert_array_equal(a, b)  # type: ignore[arg-type]


def _episode(env: gym.Env, steps: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        r = env.step(rng.uniform(-0.02, 0.02, env.action_space.shape))
        out.append(r)
        if not isinstance(env, SchonfliesFTCVectorEnv) and (r[2] or r[3]):
            break
    return out


@pytest.mark.parametrize("how", list(COPIES))
@pytest.mark.parametrize("kw", [{}, {"base": "ctc", "agent_period": 5}],
                         ids=["no_base", "base"])
def test_single_env_copies_behave_like_the_original(how, kw) -> None:
    env = SchonfliesFTCEnv(scenario="random", trajectory=SHORT, **kw)
    env.reset(seed=4)
    env.step(np.zeros(4))  # mid-episode copy
    twin = COPIES[how](env)
    a, b = _episode(env, 5000, 1), _episode(twin, 5000, 1)
    assert len(a) == len(b) and (a[-1][2] or a[-1][3])  # a whole episode
    for x, y in zip(a, b, strict=True):
        _same(list(x), list(y))
    assert len(set(float(r[1]) for r in a)) > 10  # the reward is not frozen
    _same(list(env.reset(seed=9)), list(twin.reset(seed=9)))


@pytest.mark.parametrize("how", list(COPIES))
def test_vector_env_copies_behave_like_the_original(how) -> None:
    venv = SchonfliesFTCVectorEnv(3, scenario="random", trajectory=SHORT)
    venv.reset(seed=2)
    twin = COPIES[how](venv)
    a, b = _episode(venv, 2100, 3), _episode(twin, 2100, 3)  # through the autoresets
    assert any((r[2] | r[3]).any() for r in a)
    for x, y in zip(a, b, strict=True):
        _same(list(x), list(y))


def test_pickles_are_small() -> None:
    env = gym.make("SchonfliesFTC-v0", base="anfitsm")
    env.reset(seed=0)
    assert len(pickle.dumps(env.unwrapped)) < 500_000


# --------------------------------------------------------------------------------------
# resets that cannot half-fail
# --------------------------------------------------------------------------------------
BAD_RESETS = [{"seed": 1.5}, {"seed": -1}, {"seed": True}, {"seed": "1"},
              {"options": {"scenario": {"seed": -1, "noise_theta": 1e-5}}},
              {"options": {"scenario": "papr"}}, {"options": {"bogus": 1}},
              {"options": {"scenario": {"wrench": 5}}}, {"options": [1]}]


@pytest.mark.parametrize("bad", BAD_RESETS, ids=[str(i) for i in range(len(BAD_RESETS))])
def test_failing_reset_leaves_the_single_env_unchanged(bad) -> None:
    env = SchonfliesFTCEnv(scenario="random", trajectory=SHORT)
    env.reset(seed=1)
    ref = copy.deepcopy(env)
    with pytest.raises((ValueError, TypeError)):
        env.reset(**bad)
    assert env.scenario_spec == "random" and env.scenario == ref.scenario
    _same(list(env.step(np.zeros(4))), list(ref.step(np.zeros(4))))  # running episode intact
    _same(list(env.reset()), list(ref.reset()))  # same generator state, resettable


@pytest.mark.parametrize("bad", BAD_RESETS + [{"seed": [1, 2]}],
                         ids=[str(i) for i in range(len(BAD_RESETS) + 1)])
def test_failing_reset_leaves_the_vector_env_unchanged(bad) -> None:
    venv = SchonfliesFTCVectorEnv(3, scenario="random", trajectory=SHORT)
    venv.reset(seed=1)
    ref = copy.deepcopy(venv)
    with pytest.raises((ValueError, TypeError), match=r"seed|scenario|option|unknown|must"):
        venv.reset(**bad)
    assert venv.scenario_specs == ("random",) * 3 and venv.np_random_seed == ref.np_random_seed
    _same(list(venv.step(np.zeros((3, 4)))), list(ref.step(np.zeros((3, 4)))))
    _same(list(venv.reset()), list(ref.reset()))


def test_sb3_adapter_forgets_rejected_seeds_and_options() -> None:
    venv = SchonfliesSB3VecEnv(num_envs=2, trajectory=SHORT, seed=5)
    first = venv.reset()
    np.testing.assert_array_equal(first, SchonfliesSB3VecEnv(num_envs=2, trajectory=SHORT,
                                                             seed=5).reset())
    with pytest.raises(ValueError, match="seed"):
        venv.seed(-5)
    with pytest.raises(ScenarioError):
        venv.set_options({"scenario": {"seed": -1, "noise_theta": 1e-5}})
    with pytest.raises(ValueError, match="unknown"):
        venv.set_options({"bogus": 1})
    venv.reset()  # nothing rejected was kept
    VecEnv.set_options(venv, [{"scenario": "papr"}, {}])  # stored unchecked (SB3's own)
    with pytest.raises(ScenarioError):
        venv.reset()
    venv.reset()  # forgotten after the failure
    with pytest.raises(ValueError, match="seed"):
        SchonfliesSB3VecEnv(num_envs=2, trajectory=SHORT, seed=1.5)


# --------------------------------------------------------------------------------------
# bad actions and arguments
# --------------------------------------------------------------------------------------
BAD_ACTIONS = [["1", "0", "0", "0"], np.array(["1", "0", "0", "0"]), np.ones(4, complex),
               [1j, 0, 0, 0], np.ones(4, bool), [True, False, True, False],
               np.ma.masked_array(np.zeros(4), mask=[1, 0, 0, 0]), np.zeros(4, object),
               [10**400, 0, 0, 0], [[0.0], 0, 0, 0], [0, 0, 0], np.zeros((1, 4)),
               [np.nan, 0, 0, 0], "0000", None]


@pytest.mark.parametrize("bad", BAD_ACTIONS, ids=[str(i) for i in range(len(BAD_ACTIONS))])
def test_bad_actions_are_value_errors_that_change_nothing(bad) -> None:
    env = SchonfliesFTCEnv(trajectory=SHORT)
    env.reset(seed=0)
    ref = copy.deepcopy(env)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    _same(list(env.step(np.zeros(4))), list(ref.step(np.zeros(4))))
    venv = SchonfliesFTCVectorEnv(1, trajectory=SHORT)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        venv.step(np.asarray(bad, dtype=object)[None] if bad is not None else None)


def _real(x: object) -> bool:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    return abs(x) < 1e300 and x == x


ENV = SchonfliesFTCEnv(trajectory=SHORT, scenario="random")
ELEMENT = st.one_of(st.floats(-2, 2), st.integers(-3, 3), st.floats(), st.booleans(),
                    st.text(max_size=2), st.complex_numbers(max_magnitude=2), st.none(),
                    st.just(10**400), st.lists(st.floats(-1, 1), max_size=2))


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(action=st.lists(ELEMENT, min_size=3, max_size=5) | st.lists(st.floats(-2, 2), min_size=4,
                                                                    max_size=4),
       as_array=st.booleans())
def test_env_steps_real_actions_and_refuses_the_rest(action, as_array) -> None:
    if ENV.core.terminated[0] or ENV.core.truncated[0]:
        ENV.reset()
    a: object = action
    if as_array:
        try:
            a = np.array(action)
        except ValueError:
            pass
    if isinstance(a, np.ndarray):  # numpy made it an array: its dtype decides
        real = a.shape == (4,) and a.dtype.kind in "fiu" and bool(np.isfinite(a).all())
    else:
        real = len(action) == 4 and all(_real(x) for x in action)
    before = ENV.core.obs.copy()
    if real:
        obs, r, *_ = ENV.step(a)
        assert np.isfinite(obs).all() and np.isfinite(r)
    else:
        with pytest.raises(ValueError):
            ENV.step(a)
        np.testing.assert_array_equal(ENV.core.obs, before)


@pytest.mark.parametrize("kw", [{"error_bound": True}, {"error_bound": -1}, {"error_bound": "x"},
                                {"reward_scale": np.nan}, {"effort_weight": 1j},
                                {"agent_period": 2.0}, {"scenario": 5},
                                {"sim": {"tau_max": 30}}, {"base": 3}])
def test_bad_constructor_args(kw) -> None:
    with pytest.raises((ValueError, TypeError)):
        gym.make("SchonfliesFTC-v0", **kw)
    with pytest.raises((ValueError, TypeError)):
        SchonfliesFTCVectorEnv(2, **kw)
    with pytest.raises(ValueError, match="render_mode"):
        SchonfliesFTCEnv(render_mode=3)  # type: ignore[arg-type]


@pytest.mark.parametrize("kw", [{"parallel": "yes"}, {"num_envs": True}, {"num_envs": 2.0},
                                {"num_envs": 0}, {"num_envs": 10**400}])
def test_bad_vector_args(kw) -> None:
    with pytest.raises(ValueError, match="parallel|num_envs"):
        gym.make_vec("SchonfliesFTC-v0", **{"num_envs": 2, **kw})


def test_numpy_scalars_are_accepted_by_the_env() -> None:
    env = gym.make("SchonfliesFTC-v0", error_bound=np.float32(0.2), trajectory=SHORT,
                   reward_scale=np.int64(2))
    env.reset(seed=np.int64(3))
    env.step(np.zeros(4, np.float32))
