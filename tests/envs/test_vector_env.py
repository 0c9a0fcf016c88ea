"""The native vector environment and its SB3 adapter: batched equals single (autoreset
included), Gymnasium's same-step layout, SB3 PPO/SAC/evaluate_policy, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from support import TINY

from controllers.base import Controller
from schonflies_env import ENV_ID
from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv
from schonflies_env.task import observation as O

TOL = 1e-12


class PD(Controller):
    state_dim = 0

    def __init__(self, kp: float = 200.0) -> None:
        super().__init__()
        self.kp = kp

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 0))

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        e = obs[:, O.THETA] - obs[:, O.THETA_D]
        ed = obs[:, O.THETA_DOT] - obs[:, O.THETA_DOT_D]
        return -self.kp * e - 20.0 * ed


def policy(obs: np.ndarray, step: int) -> np.ndarray:
    """PD on every sub-environment, plus a push that loses sub-environment 1 now and then
    (so that terminations and truncations both autoreset)."""
    a, _ = PD().predict(obs[:, :25])
    a = a + 0.02 * np.sin(np.arange(a.size).reshape(a.shape) + 0.01 * step)
    if obs.shape[0] > 1 and 150 <= step % 700 < 260:
        a[1] = 1.0
    return a


def close(a, b) -> bool:
    return bool(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)), initial=0.0) <= TOL)


SCENARIOS = ["random", "paper", "nominal"]


@pytest.mark.parametrize("kw", [{}, {"parallel": True},
                                {"base": PD(kp=100.0), "agent_period": 3, "residual_scale": 1.0}])
@pytest.mark.slow
def test_batched_equals_single_with_autoreset(kw):
    """Sub-environment i with seed 11 + i is gym.make's env reset with that
    seed, reset again (unseeded) at each end, over several episodes, <= 1e-12."""
    n, seed = 3, 11
    steps = 900 if kw.get("agent_period") else (1100 if kw.get("parallel") else 2500)
    venv = gym.make_vec(ENV_ID, num_envs=n, trajectory=TINY, scenario=SCENARIOS, **kw)
    assert isinstance(venv, SchonfliesFTCVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    single_kw = {k: v for k, v in kw.items() if k != "parallel"}
    envs = [gym.make(ENV_ID, trajectory=TINY, scenario=s, **single_kw) for s in SCENARIOS]
    vobs, vinfo = venv.reset(seed=seed)
    sobs = np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])
    assert close(vobs, sobs)
    ends = {"term": 0, "trunc": 0}
    for step in range(steps):
        act = policy(vobs, step)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(act)
        for i, e in enumerate(envs):
            o, r, te, tr, info = e.step(act[i])
            assert (te, tr) == (vterm[i], vtrunc[i])
            assert abs(r - vrew[i]) <= TOL
            if te or tr:
                ends["term" if te else "trunc"] += 1
                assert vinfo["_final_obs"][i] and close(vinfo["final_obs"][i], o)
                fin = vinfo["final_info"]
                for key in ("ITAE", "ITASE", "IASE", "torque", "fault_torque", "task_error"):
                    assert fin["_" + key][i] and close(fin[key][i], info[key])
                assert fin["lost"][i] == info["lost"]
                o, rinfo = e.reset()
                assert vinfo["scenario"][i] == rinfo["scenario"]
                assert not vinfo["_torque"][i]
            else:
                assert vinfo["_torque"][i]
                for key in ("torque", "fault_torque", "task_error", "fault_active"):
                    assert close(vinfo[key][i], info[key])
            assert close(vobs[i], o)
    assert ends["term"] >= 1 and ends["trunc"] >= 2


def test_same_step_layout_matches_gymnasium_sync_vector_env():
    """Our info dict has the keys and masks of SyncVectorEnv(autoreset_mode=SAME_STEP)."""
    n = 3
    ours = gym.make_vec(ENV_ID, num_envs=n, trajectory=TINY, scenario=SCENARIOS)
    sync = gym.vector.SyncVectorEnv(
        [lambda s=s: gym.make(ENV_ID, trajectory=TINY, scenario=s) for s in SCENARIOS],
        autoreset_mode=AutoresetMode.SAME_STEP)
    o1, i1 = ours.reset(seed=0)
    o2, i2 = sync.reset(seed=0)
    assert close(o1, o2) and i1.keys() == i2.keys()
    seen_end = False
    for step in range(1100):
        act = policy(o1, step)
        o1, r1, t1, tr1, i1 = ours.step(act)
        o2, r2, t2, tr2, i2 = sync.step(act)
        assert close(o1, o2) and close(r1, r2)
        assert np.array_equal(t1, t2) and np.array_equal(tr1, tr2)
        assert i1.keys() == i2.keys(), (sorted(i1), sorted(i2))
        for k in i1:
            if k.startswith("_"):
                assert np.array_equal(i1[k], i2[k]), k
        if "final_info" in i1:
            seen_end = True
            assert i1["final_info"].keys() == i2["final_info"].keys()
            for k, v in i1["final_info"].items():
                m = i1["final_info"]["_" + k.lstrip("_")]
                assert np.array_equal(np.asarray(v)[m], np.asarray(i2["final_info"][k])[m]) \
                    or close(np.asarray(v)[m], np.asarray(i2["final_info"][k])[m]), k
    assert seen_end


def test_each_sub_environment_its_own_seed_and_scenario():
    venv = gym.make_vec(ENV_ID, num_envs=4, trajectory=TINY, scenario="random")
    venv.reset(seed=0)
    first = venv.unwrapped.scenarios
    assert len({s.seed for s in first}) == 4  # four different random scenarios
    venv.reset(seed=0)
    assert venv.unwrapped.scenarios == first
    venv.reset(seed=[0, None, None, 3])
    assert venv.unwrapped.scenarios[0] == first[0] and venv.unwrapped.scenarios[3] == first[3]
    _, info = venv.reset(options={"scenario": ["nominal", "paper", "random", "nominal"]})
    assert [n.split("-")[0] for n in info["scenario"]] == ["nominal", "paper", "random",
                                                           "nominal"]
    obs, info = venv.reset(options={"scenario": "paper_nofault",
                                    "reset_mask": np.array([False, True, False, False])})
    assert list(info["_scenario"]) == [False, True, False, False]
    assert [s.name.split("-")[0] for s in venv.unwrapped.scenarios] == [
        "nominal", "paper_nofault", "random", "nominal"]


def test_vector_bad_input():
    venv = gym.make_vec(ENV_ID, num_envs=2, trajectory=TINY)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 4)))
    venv.reset(seed=0)
    for bad in (np.zeros((3, 4)), np.zeros(4), np.full((2, 4), np.nan)):
        with pytest.raises(ValueError, match="action must"):
            venv.step(bad)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="one scenario per"):
        venv.reset(options={"scenario": ["paper"]})
    from schonflies_env.robot.errors import ScenarioError

    with pytest.raises(ScenarioError):
        gym.make_vec(ENV_ID, num_envs=2, scenario=["paper", "papr"])
    with pytest.raises(ValueError, match="num_envs"):
        SchonfliesFTCVectorEnv(num_envs=0)


# --------------------------------------------------------------------------- SB3 adapter


def test_sb3_adapter_terminal_observation_and_truncation_flag():
    native = SchonfliesFTCVectorEnv(3, trajectory=TINY, scenario=SCENARIOS)
    sb3 = SchonfliesSB3VecEnv(3, trajectory=TINY, scenario=SCENARIOS)
    sb3.seed(4)
    o_sb3 = sb3.reset()
    o_nat, _ = native.reset(seed=4)
    assert close(o_sb3, o_nat)
    assert [d["scenario"].split("-")[0] for d in sb3.reset_infos] == ["random", "paper",
                                                                      "nominal"]
    seen = set()
    for step in range(1100):
        act = policy(o_nat, step)
        o_nat, r, te, tr, info = native.step(act)
        o_sb3, r2, dones, infos = sb3.step(act)
        assert close(o_sb3, o_nat) and close(r, r2)
        assert np.array_equal(dones, te | tr) and len(infos) == 3
        for i in range(3):
            assert infos[i]["TimeLimit.truncated"] == bool(tr[i] and not te[i])
            if dones[i]:
                assert close(infos[i]["terminal_observation"], info["final_obs"][i])
                assert infos[i]["ITAE"] == info["final_info"]["ITAE"][i]
                seen.add("trunc" if tr[i] else "term")
            else:
                assert "terminal_observation" not in infos[i]
    assert seen == {"term", "trunc"}


def test_sb3_adapter_attributes_and_methods():
    sb3 = SchonfliesSB3VecEnv(3, trajectory=TINY, render_mode="rgb_array")
    sb3.reset()
    assert sb3.get_attr("render_mode") == ["rgb_array"] * 3
    assert sb3.get_attr("agent_period", indices=[0, 2]) == [1, 1]
    assert [s.name for s in sb3.get_attr("scenario")] == ["paper"] * 3
    assert sb3.has_attr("nominal") and not sb3.has_attr("no_such_attribute")
    sb3.set_attr("scenario_spec", "nominal", indices=[1])
    sb3.reset()
    assert [s.name for s in sb3.get_attr("scenario")] == ["paper", "nominal", "paper"]
    with pytest.raises(ValueError, match="shared"):
        sb3.set_attr("reward_scale", 2.0, indices=[0])
    with pytest.raises(AttributeError):
        sb3.set_attr("scenario", "paper")
    frames = sb3.env_method("render", indices=[2])
    assert len(frames) == 1 and frames[0].dtype == np.uint8
    assert sb3.env_method("render_env", indices=[0, 1])[1].shape == frames[0].shape
    assert sb3.env_is_wrapped(gym.Wrapper) == [False] * 3
    sb3.set_options({"scenario": "paper_nofault"})
    sb3.reset()
    assert [s.name for s in sb3.get_attr("scenario")] == ["paper_nofault"] * 3
    sb3.close()


@pytest.fixture
def one_torch_thread():
    """Small networks on a shared 2-core machine: one thread is ~10x faster than two."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.mark.parametrize("algo", ["PPO", "SAC"])
def test_sb3_trains_and_evaluates_on_the_adapter(algo, one_torch_thread):
    """PPO and SAC train a few hundred steps through the adapter (residual
    mode, 2 ms agent), and evaluate_policy scores the model and an analytic controller."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(SchonfliesSB3VecEnv(2, trajectory=TINY, scenario="random", base=PD(),
                                          reward_scale=1e3))
    if algo == "PPO":
        model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                        device="cpu")
    else:
        model = sb3.SAC("MlpPolicy", venv, learning_starts=50, batch_size=32, seed=0,
                        device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    mean, std = evaluate_policy(model, venv, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and mean < 0.0
    # An analytic controller is a policy too (torque agent: base='none', one period/step).
    plain = SchonfliesSB3VecEnv(2, trajectory=TINY, scenario="nominal")
    rets, lens = evaluate_policy(PD(), plain, n_eval_episodes=2, return_episode_rewards=True,
                                 warn=False)
    assert lens == [1000, 1000] and all(r < 0.0 for r in rets)


def test_threaded_serial_and_auto_kernels_are_bit_identical(monkeypatch):
    """The batch may switch kernels mid-episode (parallel=None): results cannot depend on it."""
    from schonflies_env.sim.scenario import random_scenario
    from schonflies_env.task import episode as E

    rng = np.random.default_rng(0)
    scs = [random_scenario(rng) for _ in range(64)]
    used = {"threaded": 0}
    threaded_kernel = E.episode_step_batch_parallel

    def counting(*a):
        used["threaded"] += 1
        return threaded_kernel(*a)

    monkeypatch.setattr(E, "episode_step_batch_parallel", counting)
    runs = []
    for parallel in (False, True, None):
        b = E.EpisodeBatch(scs, trajectory=TINY, parallel=parallel)
        b.reset(seeds=list(range(64)))
        obs, out = [], []
        for k in range(250):
            a, _ = PD().predict(b.obs)
            b.step(a + 0.05 * np.sin(k + np.arange(256).reshape(64, 4)))
            obs.append(b.obs.copy())
            out.append(b.out.copy())
        runs.append((np.array(obs), np.array(out)))
    assert used["threaded"] > 250  # the forced run, and the auto run's probes
    for other in runs[1:]:
        assert np.array_equal(runs[0][0], other[0]) and np.array_equal(runs[0][1], other[1])
