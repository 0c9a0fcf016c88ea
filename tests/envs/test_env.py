"""SchonfliesFTC-v0: registration, the checkers, determinism, reward = -ITAE, termination
that never pays, scenarios, fault ground truth, rendering and clear errors."""

from __future__ import annotations

import importlib
import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry
from support import PD, SHORT

import schonflies_env
from controllers.base import Controller
from schonflies_env import ENV_ID
from schonflies_env.envs.env import SchonfliesFTCEnv
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.scenario import Scenario, named_scenario
from schonflies_env.task import observation as O

L = 2e-4


def make(**kw) -> gym.Env:
    kw.setdefault("trajectory", SHORT)
    return gym.make(ENV_ID, **kw)


def run(env: gym.Env, policy, seed: int | None = 0, options=None, max_steps: int = 10**6):
    """One episode; returns (observations, rewards, infos, terminated)."""
    obs, _ = env.reset(seed=seed, options=options)
    obs_log, rew, infos = [obs], [], []
    state = None
    for _ in range(max_steps):
        if callable(policy) and not isinstance(policy, Controller):
            a = policy(obs)
        else:
            a, state = policy.predict(obs, state)
        obs, r, term, trunc, info = env.step(a)
        obs_log.append(obs)
        rew.append(r)
        infos.append(info)
        if term or trunc:
            return np.array(obs_log), np.array(rew), infos, term
    raise AssertionError("episode did not end")


# --------------------------------------------------------------------------- registration


def test_registered_once_with_vector_entry_point():
    spec = registry[ENV_ID]
    assert spec.entry_point == "schonflies_env.envs.env:SchonfliesFTCEnv"
    assert spec.vector_entry_point == "schonflies_env.envs.vector_env:SchonfliesFTCVectorEnv"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registration would warn ("Overriding environment")
        importlib.reload(schonflies_env)
    assert registry[ENV_ID] is spec


def test_module_qualified_id():
    env = gym.make("schonflies_env:SchonfliesFTC-v0", trajectory=SHORT)
    assert env.unwrapped.spec.id == ENV_ID
    obs, info = env.reset(seed=0)
    assert obs.shape == (25,) and info["scenario"] == "paper" and len(info["faults"]) == 4


# --------------------------------------------------------------------------- checkers


@pytest.mark.parametrize("kw", [{}, {"scenario": "random", "render_mode": "rgb_array"},
                                {"base": PD(), "agent_period": 4}])
def test_gymnasium_and_sb3_env_checkers(kw):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = make(**kw).unwrapped
    gym_check(env)
    sb3_check(env, warn=True)


def test_same_seed_gives_bit_identical_episode():
    pd = PD()
    a = run(make(scenario="random"), pd, seed=7)
    b = run(make(scenario="random"), pd, seed=7)
    c = run(make(scenario="random"), pd, seed=8)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    for ia, ib in zip(a[2], b[2], strict=True):
        assert ia.keys() == ib.keys()
        for k in ia:
            assert np.array_equal(ia[k], ib[k])
    assert not np.array_equal(a[0][1:, :8], c[0][1:, :8])  # another seed, another episode


def test_reseeding_restarts_the_stream():
    env = make(scenario="random")
    first = run(env, PD(), seed=3)
    run(env, PD(), seed=None)  # an unseeded episode in between
    again = run(env, PD(), seed=3)
    assert np.array_equal(first[0], again[0])


# --------------------------------------------------------------------------- reward


def test_return_is_minus_itae_from_the_logged_errors():
    """With the exact model and no noise the observation is the true state, so ITAE can be
    recomputed from the observations alone (right-endpoint rule on t_k = k L)."""
    obs, rew, infos, term = run(make(scenario="nominal"), PD(), seed=0)
    assert not term and len(rew) == round(SHORT.duration / L)
    e = obs[1:, O.THETA] - obs[1:, O.THETA_D]
    t = obs[1:, O.TIME]
    assert np.allclose(t, np.arange(1, len(rew) + 1) * L, rtol=0, atol=1e-15)
    itae = float(np.sum(t * np.abs(e).sum(axis=1)) * L)
    iase = float(np.sum((e**2).sum(axis=1)) * L)
    itase = float(np.sum(t * (e**2).sum(axis=1)) * L)
    end = infos[-1]
    assert itae > 0.0
    assert -rew.sum() == pytest.approx(itae, rel=1e-12)
    assert end["ITAE"] == pytest.approx(itae, rel=1e-12)
    assert end["ITASE"] == pytest.approx(itase, rel=1e-12)
    assert end["IASE"] == pytest.approx(iase, rel=1e-12)
    assert end["lost"] is False


def test_reward_scale_and_effort_term():
    pd = PD()
    _, r1, i1, _ = run(make(scenario="nominal"), pd)
    _, r2, _, _ = run(make(scenario="nominal", reward_scale=1e3), pd)
    assert np.allclose(r2, 1e3 * r1, rtol=1e-12, atol=0)
    obs, r3, i3, _ = run(make(scenario="nominal", effort_weight=0.5), pd)
    a2 = np.array([(np.asarray(i["torque"]) / 30.0) ** 2 for i in i3]).sum(axis=1)
    assert np.allclose(r3 - r1, -0.5 * a2 * L, rtol=1e-9, atol=1e-18)
    assert i3[-1]["ITAE"] == i1[-1]["ITAE"]  # the criteria are the tracking error's alone


# --------------------------------------------------------------------------- termination


def _lost_policies():
    return {
        "zero torque": lambda obs: np.zeros(4),
        "full torque": lambda obs: np.ones(4),
        "positive feedback": PD(kp=-200.0, kd=0.0),
        "drifting target": lambda obs: PD(offset=0.25 * obs[O.TIME] / SHORT.duration)
        .predict(obs)[0],
    }


def _in_bound_policies():
    return {"pd": PD(), "soft pd": PD(kp=40.0, kd=4.0), "offset pd": PD(offset=0.12)}


def test_early_termination_never_beats_finishing():
    """Every policy that loses the robot returns less than the worst policy
    that finishes, and a loss costs at least the rest of the episode at the bound."""
    bound = 0.2
    lost, kept = {}, {}
    for name, pol in _lost_policies().items():
        obs, rew, infos, term = run(make(scenario="paper"), pol)
        assert term and infos[-1]["lost"], name
        lost[name] = rew.sum()
        k = len(rew)
        k_end = round(SHORT.duration / L)
        rest = L * L * (k_end * (k_end + 1) - k * (k + 1)) / 2  # sum of t_j L, j > k
        assert rew[-1] <= -4.0 * bound * rest, name
    for name, pol in _in_bound_policies().items():
        obs, rew, infos, term = run(make(scenario="paper"), pol)
        assert not term, name
        kept[name] = rew.sum()
    assert max(lost.values()) < min(kept.values()), (lost, kept)


@pytest.mark.parametrize("k_switch", [200, 1000, 1700])
def test_loss_costs_more_than_any_continuation(k_switch):
    """What test_early_termination_never_beats_finishing rests on: from the same history,
    driving the robot out at step k returns less than continuing in bounds, with a good or a
    bound-hugging policy."""
    pd, hug = PD(), PD(offset=0.15)
    push = PD(kp=-400.0, kd=0.0)  # positive feedback: leaves the bound within ~40 ms

    def switched(after):
        def pol(obs):
            k = round(obs[O.TIME] / L)
            return (pd if k < k_switch else after).predict(obs)[0]
        return pol

    _, r_lost, i_lost, term = run(make(scenario="paper"), switched(push))
    assert term and len(r_lost) > k_switch
    for cont in (pd, hug):
        _, r_kept, _, t2 = run(make(scenario="paper"), switched(cont))
        assert not t2
        assert np.array_equal(r_lost[:k_switch], r_kept[:k_switch])  # same history
        assert r_lost.sum() < r_kept.sum()


# --------------------------------------------------------------------------- scenarios


def test_named_scenarios_and_fault_ground_truth():
    for name in ("paper", "paper_nofault", "nominal"):
        env = make(scenario=name)
        obs, info = env.reset(seed=0)
        assert info["scenario"] == name
        assert env.unwrapped.scenario == named_scenario(name)
    # The paper's fault (Eq. 44) starts at T_f = 1.5 s: use the default 3.5 s reference.
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    pd = PD()
    obs, _ = env.reset(seed=0)
    for k in range(1, 8000):
        obs, r, term, trunc, info = env.step(pd.predict(obs)[0])
        t0 = (k - 1) * L  # the fault is evaluated at the period's start
        assert info["fault_active"].all() == (t0 >= 1.5)
        if t0 < 1.5:
            assert np.all(info["fault_torque"] == 0.0)
    assert np.all(np.abs(info["fault_torque"]) > 0.1)
    delivered = info["torque"] - info["fault_torque"]
    assert not np.allclose(delivered, info["torque"])


def test_fault_ground_truth_of_a_bias_fault():
    """A step bias b on a3 (index 2) from t = 0.1 s: Φ = commanded - delivered = -b exactly."""
    sc = {"name": "bias3", "faults": [{"actuator": 3, "kind": "bias", "onset": 0.1,
                                       "magnitude": 1.5, "rate": 0.0}]}
    obs, rew, infos, term = run(make(scenario=sc), PD())
    for k, info in enumerate(infos):
        active = k * L >= 0.1
        assert list(info["fault_active"]) == [False, False, active, False]
        assert info["fault_torque"][2] == (-1.5 if active else 0.0)
        assert np.all(info["fault_torque"][[0, 1, 3]] == 0.0)


def test_scenario_sources_and_reset_option(tmp_path):
    sc = Scenario(name="mine", mass_scale=1.1, payload=0.05)
    path = tmp_path / "mine.json"
    sc.save(path)
    for spec in (sc, sc.to_dict(), path, str(path)):
        env = make(scenario=spec)
        env.reset(seed=0)
        assert env.unwrapped.scenario == sc
    env = make()
    _, info = env.reset(seed=0, options={"scenario": "nominal"})
    assert info["scenario"] == "nominal"
    _, info = env.reset()  # the option holds for the following episodes
    assert info["scenario"] == "nominal"


def test_random_scenario_drawn_from_np_random():
    env = make(scenario="random")
    scs = []
    for seed in (0, 0, 1):
        env.reset(seed=seed)
        scs.append(env.unwrapped.scenario)
    assert scs[0] == scs[1] and scs[0] != scs[2]
    env.reset()
    assert env.unwrapped.scenario != scs[0]  # the next episode draws a new one


# --------------------------------------------------------------------------- bad input


def test_bad_actions_raise_and_change_nothing():
    env = make(scenario="nominal")
    obs, _ = env.reset(seed=0)
    for bad in (np.zeros(3), np.zeros((1, 4)), 0.5, [0.1, 0.2, 0.3, 0.4, 0.5],
                np.array([0.0, np.nan, 0.0, 0.0]), np.array([np.inf, 0.0, 0.0, 0.0])):
        with pytest.raises(ValueError, match="action must"):
            env.step(bad)
    assert env.unwrapped.batch.k[0] == 0
    obs2, *_ = env.step(np.zeros(4))
    assert obs2[O.TIME] == pytest.approx(L)


def test_step_order_errors():
    env = make(scenario="nominal").unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))
    run(env, lambda obs: np.ones(4))  # lost early
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))


def test_bad_scenarios_fail_at_make_or_reset(tmp_path):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    bad_key = tmp_path / "key.json"
    bad_key.write_text(json.dumps({"name": "x", "mass_scael": 1.0}))
    bad_fault = tmp_path / "fault.json"
    bad_fault.write_text(json.dumps({"faults": [{"actuator": 1, "kind": "gremlin"}]}))
    cases = ["papr", tmp_path / "missing.json", bad_json, bad_key, bad_fault,
             {"noise_theta": -1.0}, 42]
    for spec in cases:
        with pytest.raises(ScenarioError):
            make(scenario=spec)
        env = make()
        with pytest.raises(ScenarioError):
            env.reset(seed=0, options={"scenario": spec})
    with pytest.raises(ValueError, match="unknown reset options"):
        make().reset(options={"scenaro": "paper"})


def test_bad_arguments():
    for kw in ({"error_bound": 0.0}, {"reward_scale": -1.0}, {"effort_weight": np.nan},
               {"base": "no_such_controller"}, {"agent_period": 0},
               {"residual_scale": 0.3}):
        with pytest.raises(ValueError):
            make(**kw)
    with pytest.raises(ValueError, match="render_mode"):
        SchonfliesFTCEnv(render_mode="human")


# --------------------------------------------------------------------------- render


def test_render_rgb_array():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.std() > 5.0  # a drawing, not a blank canvas
    pd = PD()
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        obs, *_ = env.step(pd.predict(obs)[0])
    later = env.render()
    assert later.shape == first.shape and not np.array_equal(later, first)
    env = make()
    env.reset(seed=0)
    assert env.render() is None


@pytest.mark.parametrize("name", ["anfitsm", "smc", "ctc"])
def test_evaluate_policy_scores_controllers_with_minus_itae(name):
    """SB3's evaluate_policy takes an analytic controller as is, and its return
    equals -ITAE recomputed from an independently logged run (noise-free: obs = truth).
    Through gym.make (SB3 wraps it in a DummyVecEnv, whose reward buffer is float32) to
    float32 precision; through the native SB3 adapter (float64) to 1e-12."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from controllers import make_controller
    from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv

    obs, rew, infos, term = run(make(scenario="paper_nofault"), make_controller(name), seed=0)
    e = obs[1:, O.THETA] - obs[1:, O.THETA_D]
    itae = float(np.sum(obs[1:, O.TIME] * np.abs(e).sum(axis=1)) * L)
    assert not term and -rew.sum() == pytest.approx(itae, rel=1e-12)
    env = make(scenario="paper_nofault")
    env.reset(seed=0)
    rets, lens = evaluate_policy(make_controller(name), env, n_eval_episodes=1,
                                 return_episode_rewards=True, warn=False)
    assert lens == [len(rew)] and rets[0] == pytest.approx(-itae, rel=1e-5)
    venv = SchonfliesSB3VecEnv(1, trajectory=SHORT, scenario="paper_nofault")
    rets, lens = evaluate_policy(make_controller(name), venv, n_eval_episodes=1,
                                 return_episode_rewards=True, warn=False)
    assert lens == [len(rew)] and rets[0] == pytest.approx(-itae, rel=1e-12)
