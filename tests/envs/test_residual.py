"""Residual RL: base(obs) + α a_RL with the agent every k periods and the base at L."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from support import SHORT

from controllers import make_controller
from controllers.base import Controller
from controllers.params import RESIDUAL_SCALE_TDE, RESIDUAL_SCALE_TORQUE
from schonflies_env import ENV_ID
from schonflies_env.envs.residual import (
    DEFAULT_AGENT_PERIOD,
    BaseAlone,
)
from schonflies_env.task import observation as O

K_END = 2000
L = 2e-4


class PD(Controller):
    """Joint PD with a memory (a step counter) so that memory handling is exercised."""

    state_dim = 1

    def __init__(self, kp: float = 200.0, kd: float = 20.0) -> None:
        super().__init__()
        self.kp, self.kd = kp, kd

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 1))

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        state[:, 0] += 1.0
        e = obs[:, O.THETA] - obs[:, O.THETA_D]
        ed = obs[:, O.THETA_DOT] - obs[:, O.THETA_DOT_D]
        # a tiny memory-dependent term: a base called too often or too rarely differs
        return -self.kp * e - self.kd * ed + 1e-3 * np.sin(state)


def base_alone(base: Controller, scenario, seed: int, lose_at: int | None = None):
    """The base controller's own episode on the plain environment (one step = one period)."""
    env = gym.make(ENV_ID, trajectory=SHORT, scenario=scenario)
    obs, _ = env.reset(seed=seed)
    log, rew, torque = [obs], [], []
    state = None
    while True:
        a, state = base.predict(obs, state)
        if lose_at is not None and len(rew) >= lose_at:
            a = np.ones(4)
        obs, r, term, trunc, info = env.step(a)
        log.append(obs)
        rew.append(r)
        torque.append(info["torque"])
        if term or trunc:
            return np.array(log), np.array(rew), np.array(torque), info, term


@pytest.mark.parametrize("base_name,scenario,k", [("pd", "random", 7), ("ctc", "paper", 10),
                                                  ("anfitsm", "random", 3)])
def test_zero_residual_equals_the_base_bit_for_bit(base_name, scenario, k):
    base = PD() if base_name == "pd" else make_controller(base_name)
    ref_obs, ref_rew, ref_tau, ref_info, ref_term = base_alone(base, scenario, seed=5)
    if base_name != "pd":
        base = make_controller(base_name)  # a fresh instance: no shared state
    env = gym.make(ENV_ID, trajectory=SHORT, scenario=scenario, base=base, agent_period=k)
    obs, _ = env.reset(seed=5)
    assert obs.shape == (29,)
    got_obs, got_rew = [obs], []
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(4))
        got_obs.append(obs)
        got_rew.append(r)
        if term or trunc:
            break
    got_obs = np.array(got_obs)
    n = len(ref_rew)
    assert term == ref_term
    assert len(got_rew) == -(-n // k)  # the last agent step is cut short by the end
    steps = np.minimum(np.arange(len(got_obs)) * k, n)
    assert np.array_equal(got_obs[:, :25], ref_obs[steps])
    sums = [sum(ref_rew[j:j + k], 0.0) for j in range(0, n, k)]
    assert np.array_equal(np.array(got_rew), np.array(sums))
    for key in ("ITAE", "ITASE", "IASE", "lost"):
        assert info[key] == ref_info[key]
    assert np.array_equal(info["torque"], ref_tau[-1])


def test_base_action_in_the_observation_is_what_the_base_commands():
    base = PD()
    _, _, ref_tau, _, _ = base_alone(base, "nominal", seed=0)
    env = gym.make(ENV_ID, trajectory=SHORT, scenario="nominal", base=PD(), agent_period=4)
    obs, _ = env.reset(seed=0)
    for j in range(20):
        announced = obs[25:29].copy()
        obs, _, _, _, info = env.step(np.zeros(4))
        if j == 0:
            # the first period's torque is the announced action, saturated and scaled
            assert np.array_equal(ref_tau[0], np.clip(announced, -1, 1) * 30.0)
    assert np.array_equal(info["torque"], ref_tau[4 * 20 - 1])


def test_residual_adds_alpha_times_the_action():
    alpha = 0.25
    env = gym.make(ENV_ID, trajectory=SHORT, scenario="nominal", base=PD(), agent_period=1,
                   residual_scale=alpha)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.uniform(-1.5, 1.5, 4)  # beyond the box: clipped to [-1, 1] first
        ub = obs[25:29]
        obs, _, _, _, info = env.step(a)
        want = 30.0 * np.clip(ub + alpha * np.clip(a, -1, 1), -1, 1)
        assert np.allclose(info["torque"], want, rtol=0, atol=1e-12)


def test_lost_inside_the_inner_loop_stops_there():
    """The base drives the robot out mid agent-step: the episode ends at the same period,
    with the same return, as the base alone; the later periods are not simulated."""

    class Lose(PD):
        def torque(self, obs, state):
            tau = super().torque(obs, state)
            return np.where(obs[:, O.TIME:O.TIME + 1] >= 0.1, 30.0, tau)

    ref_obs, ref_rew, _, ref_info, ref_term = base_alone(Lose(), "nominal", seed=0)
    assert ref_term
    k = next(k for k in (9, 8, 7) if len(ref_rew) % k)  # so that it ends inside a step
    env = gym.make(ENV_ID, trajectory=SHORT, scenario="nominal", base=Lose(), agent_period=k)
    env.reset(seed=0)
    total = 0.0
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(4))
        total += r
        if term or trunc:
            break
    assert term and info["lost"]
    assert obs[O.TIME] == ref_obs[-1, O.TIME]
    assert total == pytest.approx(ref_rew.sum(), rel=1e-13)


def test_torque_agent_holds_its_action_over_k_periods():
    """base='none', agent_period=k is the plain environment with each action repeated k
    times (frame skip), bit for bit, rewards summed."""
    k = 6
    rng = np.random.default_rng(3)
    plain = gym.make(ENV_ID, trajectory=SHORT, scenario="random")
    held = gym.make(ENV_ID, trajectory=SHORT, scenario="random", agent_period=k)
    o1, _ = plain.reset(seed=2)
    o2, _ = held.reset(seed=2)
    pd = PD()
    for _ in range(K_END // k + 1):
        a = pd.predict(o2)[0] + 0.05 * rng.standard_normal(4)
        rs = 0.0
        for _ in range(k):
            o1, r1, t1, tr1, _ = plain.step(a)
            rs += r1
            if t1 or tr1:
                break
        o2, r2, t2, tr2, _ = held.step(a)
        assert np.array_equal(o1, o2) and r2 == rs and (t1, tr1) == (t2, tr2)
        if t2 or tr2:
            break
    assert tr2 and o2[O.TIME] == pytest.approx(SHORT.duration)


def test_defaults_and_bad_arguments():
    env = gym.make(ENV_ID, trajectory=SHORT, base="ctc").unwrapped
    assert env.agent_period == DEFAULT_AGENT_PERIOD == 10
    assert env.residual_scale == RESIDUAL_SCALE_TORQUE == 0.3
    for tde in ("anfitsm", "hsia", "jin"):  # a TDE base turns r into r / M~ (docs/rl.md)
        assert gym.make(ENV_ID, trajectory=SHORT, base=tde).unwrapped.residual_scale == \
            RESIDUAL_SCALE_TDE == 0.001
    assert env.dt == pytest.approx(10 * L)
    assert env.observation_space.shape == (29,)
    plain = gym.make(ENV_ID, trajectory=SHORT).unwrapped
    assert plain.agent_period == 1 and plain.observation_space.shape == (25,)
    for kw in ({"base": "ctc", "agent_period": 0}, {"base": "ctc", "agent_period": 2.5},
               {"base": "ctc", "residual_scale": -0.1}, {"residual_scale": 0.2},
               {"base": "lqr"}, {"base": 3}):
        with pytest.raises((ValueError, TypeError)):
            gym.make(ENV_ID, trajectory=SHORT, **kw)
    env = gym.make(ENV_ID, trajectory=SHORT, base=PD())
    env.reset(seed=0)
    for bad in (np.array([np.nan, 0, 0, 0]), np.zeros(5)):
        with pytest.raises(ValueError, match="action must"):
            env.step(bad)


def test_residual_filter_is_a_first_order_low_pass_of_the_held_residual():
    """residual_filter = T_f: on a base that commands nothing (so the command is the
    residual alone), a residual switched on at t = 0 and held enters as
    α τ_max (1 - e^{-t/T_f}) at the period ends, and a switch back to 0 decays as
    e^{-t/T_f}; 0 is no filter, bit for bit."""

    class Zero(PD):
        def torque(self, obs, state):
            return np.zeros((obs.shape[0], 4))

    alpha, tf, k = 0.05, 2e-3, 10
    kw = {"trajectory": SHORT, "scenario": "nominal", "agent_period": k,
          "residual_scale": alpha}
    filt = gym.make(ENV_ID, base=Zero(), residual_filter=tf, **kw)
    plain = gym.make(ENV_ID, base=Zero(), **kw)
    zero = gym.make(ENV_ID, base=Zero(), residual_filter=0.0, **kw)
    filt.reset(seed=0), plain.reset(seed=0), zero.reset(seed=0)
    top = alpha * 30.0
    for j in range(1, 6):
        on = j <= 3
        a = np.ones(4) if on else np.zeros(4)
        _, _, _, _, i_plain = plain.step(a)
        _, _, _, _, i_zero = zero.step(a)
        assert np.array_equal(i_plain["torque"], i_zero["torque"])
        assert np.allclose(i_plain["torque"], top if on else 0.0, rtol=0, atol=1e-12)
        _, _, _, _, i_filt = filt.step(a)
        t = j * k * L
        want = top * (1.0 - np.exp(-t / tf)) if on else \
            top * (1.0 - np.exp(-3 * k * L / tf)) * np.exp(-(t - 3 * k * L) / tf)
        assert np.allclose(i_filt["torque"], want, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="residual_filter"):
        gym.make(ENV_ID, trajectory=SHORT, base=PD(), residual_filter=-1.0)
    with pytest.raises(ValueError, match="residual_filter"):
        gym.make(ENV_ID, trajectory=SHORT, residual_filter=0.01)


@pytest.mark.parametrize("base_name", ["ctc", "anfitsm"])
def test_effort_meter_is_the_tuning_procedures_chattering_measure(base_name):
    """The evaluation engine's per-period meter on the residual core (the zero residual:
    the engine's vector loop) and the compiled suite runner's effort measure
    (baselines.engine.runner.effort: the tuning procedure's) agree on a noisy fault-free episode
    and on a faulty one."""
    import dataclasses

    from baselines.engine.loop import run_vector
    from baselines.engine.policies import Policy
    from baselines.engine.runner import run_suite
    from baselines.suites.heldout import random_episode
    from schonflies_env.sim.scenario import named_scenario

    # the scenarios' own noise seeds: what both the runner and the environment use
    scs = [dataclasses.replace(named_scenario(n), seed=11) for n in ("paper_noisy", "paper")]
    res = run_suite({base_name: make_controller(base_name)}, scs, trajectory=SHORT,
                    progress=False)
    eps = [random_episode(f"e{i}", sc, i, "test") for i, sc in enumerate(scs)]
    pol = Policy("alone", "alone", "residual", BaseAlone(), {"base": base_name})
    got = np.array([r.chatter for r in run_vector(pol, eps, SHORT, task=False)])
    assert np.allclose(got, res.mean_dtau[0], rtol=1e-12, atol=0)
    assert got[0] > 0


def test_base_gains_build_the_base_with_those_gains():
    """``base_gains`` (the gains a trained agent's run pins): the env's base is the named
    law with those gains, bit for bit the episode of that law given as an instance."""
    kw = dict(trajectory=SHORT, scenario="paper")
    pinned = gym.make(ENV_ID, base="ctc", base_gains={"omega_n": 35.7}, **kw)
    given = gym.make(ENV_ID, base=make_controller("ctc", omega_n=35.7), **kw)
    today = gym.make(ENV_ID, base="ctc", **kw)
    rets = []
    for env in (pinned, given, today):
        env.reset(seed=3)
        r, done = 0.0, False
        while not done:
            _, rew, term, trunc, _ = env.step(np.zeros(4))
            r, done = r + rew, term or trunc
        rets.append(r)
    assert rets[0] == rets[1]
    assert rets[0] != rets[2] or make_controller("ctc").params.omega_n == 35.7
    for bad, msg in (({"nope": 1.0}, "unknown override"), ({"omega_n": float("nan")}, "finite"),
                     ([35.7], "mapping")):
        with pytest.raises(ValueError, match=msg):
            gym.make(ENV_ID, base="ctc", base_gains=bad, **kw)
    with pytest.raises(ValueError, match="by name"):
        gym.make(ENV_ID, base="none", base_gains={"omega_n": 1.0}, **kw)
