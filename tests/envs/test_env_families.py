"""Scenario families from gym.make, reset options, the vector env and the SB3 adapter: a
family draws only what it names (many seeds), the drawn faults are in the reset info with
1-based actuators and only their kind's fields, get_attr("scenario") per sub-environment."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from support import TINY

import schonflies_env  # noqa: F401  (registers the ids)
from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.faults import FAULT_FIELDS

BIAS = {"family": "bias-small", "kinds": ["bias"], "n_faults": [1, 2], "magnitude": [-2, 2],
        "noise_theta": 0.0, "noise_theta_dot": 0.0}
DRIFT = {"family": "one-drift", "kinds": ["drift", "stuck"], "n_faults": 1,
         "magnitude": {"drift": [1.0, 3.0], "stuck": [-1.0, 1.0]},
         "noise_theta": [1e-6, 2e-6], "noise_theta_dot": 0.0}


def _check_draw(info: dict, sc, fam: dict) -> None:
    """The reset info and the drawn scenario hold only what ``fam`` names."""
    n = fam["n_faults"]
    lo, hi = (n, n) if isinstance(n, int) else n
    assert lo <= len(sc.faults) <= hi
    assert info["scenario"] == sc.name and sc.name.startswith(fam["family"] + "-")
    assert info["faults"] == [f.to_dict() for f in sc.faults]
    for f, d in zip(sc.faults, info["faults"], strict=True):
        assert f.kind in fam["kinds"]
        mag = fam["magnitude"]
        r = mag[f.kind] if isinstance(mag, dict) else mag
        assert r[0] <= f.magnitude <= r[1]
        assert d["actuator"] == f.actuator + 1 and 1 <= d["actuator"] <= 4
        assert set(d) == {"actuator", "kind", *FAULT_FIELDS[f.kind]}
    nt = fam["noise_theta"]
    nt = (nt, nt) if not isinstance(nt, list) else nt
    assert nt[0] <= sc.noise_theta <= nt[1] and sc.noise_theta_dot == 0.0


def test_a_family_from_make_draws_only_what_it_names_over_many_seeds():
    env = gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=TINY)
    names = set()
    for seed in range(300):
        _, info = env.reset(seed=seed)
        _check_draw(info, env.unwrapped.scenario, BIAS)
        names.add(info["scenario"])
    assert len(names) == 300  # one name per draw ...
    _, again = env.reset(seed=17)
    env2 = gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=TINY)
    assert env2.reset(seed=17)[1] == again  # ... stable: the same draw, the same name


def test_a_family_from_reset_options_draws_only_what_it_names():
    env = gym.make("SchonfliesFTC-v0", trajectory=TINY)
    _, info = env.reset(seed=0)
    assert info["scenario"] == "paper" and len(info["faults"]) == 4
    assert info["faults"][0] == {"actuator": 1, "kind": "paper", "onset": 1.5, "magnitude": 1.0,
                                 "rate": 10.0}
    for seed in range(200):
        opts = {"scenario": DRIFT} if seed == 0 else None
        _, info = env.reset(seed=seed, options=opts)  # the option holds for later resets
        _check_draw(info, env.unwrapped.scenario, DRIFT)
    with pytest.raises(ScenarioError, match="kind"):
        env.reset(options={"scenario": {"family": "x", "kinds": ["gremlin"]}})
    with pytest.raises(ScenarioError):
        gym.make("SchonfliesFTC-v0", scenario={"family": "x", "n_faults": 5})


def test_random_draws_have_stable_names_and_their_faults_in_the_info():
    env = gym.make("SchonfliesFTC-Random-v0", trajectory=TINY)
    _, a = env.reset(seed=3)
    _, b = env.reset(seed=3)
    assert a == b and a["scenario"].startswith("random-")
    assert a["faults"] == [f.to_dict() for f in env.unwrapped.scenario.faults]


def test_vector_env_and_sb3_adapter_show_each_draw():
    vec = gym.make_vec("SchonfliesFTC-v0", num_envs=4, scenario=[BIAS, DRIFT, "paper", BIAS],
                       trajectory=TINY, max_episode_steps=50)
    _, info = vec.reset(seed=10)
    scs = vec.unwrapped.get_attr("scenario")
    assert len(scs) == 4 and [s.name for s in scs] == list(info["scenario"])
    assert info["_faults"].all()
    for i, fam in ((0, BIAS), (1, DRIFT), (3, BIAS)):
        _check_draw({"scenario": info["scenario"][i], "faults": info["faults"][i]}, scs[i], fam)
    assert info["scenario"][0] != info["scenario"][3]  # two draws of one family
    single = gym.make("SchonfliesFTC-v0", scenario=BIAS, trajectory=TINY)
    assert single.reset(seed=13)[1]["scenario"] == info["scenario"][3]  # seed + i
    # autoreset: the new episode's draw is in the step's info
    for _ in range(50):
        _, _, term, trunc, info = vec.step(np.zeros((4, 4), dtype=np.float32))
    done = term | trunc
    assert done.any() and (info["_faults"] == done).all()
    for i in np.flatnonzero(done):
        assert info["scenario"][i] == vec.unwrapped.get_attr("scenario")[i].name
    vec.close()

    venv = SchonfliesSB3VecEnv(num_envs=3, scenario=DRIFT, trajectory=TINY, seed=5)
    venv.reset()
    scs = venv.get_attr("scenario")
    for i in range(3):
        _check_draw(venv.reset_infos[i], scs[i], DRIFT)
    venv.set_options({"scenario": BIAS})
    venv.reset()
    for i, sc in enumerate(venv.get_attr("scenario")):
        _check_draw(venv.reset_infos[i], sc, BIAS)
    venv.close()
