"""The evaluation engine: one record whatever path a policy takes.

* a compiled law and the same law behind a plain Python ``torque()`` give the same record
  (every shipped law, a dozen suite episodes, <= 1e-9 relative);
* the record's ITAE* is the environment's episode return (1e-12);
* an SB3 agent scored by the engine equals SB3's ``evaluate_policy`` on the same episodes;
* bad policies get clear errors, and a policy that breaks an episode has that episode
  recorded as failed with the reason while the rest of the run is kept.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from support import SHORT, env_return

from baselines.engine import PolicyError, evaluate, resolve_policies, resolve_policy
from baselines.engine.loop import run_compiled, run_vector
from baselines.suites.benchmark import load_suite
from controllers import registry
from controllers.base import Controller
from controllers.registry import make_controller
from schonflies_env import ENV_ID
from schonflies_env.robot.params import SimConfig

FIELDS = ("itae_star", "itae", "itase", "iase", "itae_task", "itase_task", "iase_task",
          "chatter", "saturation_share")
TRAINED = Path(__file__).resolve().parents[2] / "baselines" / "rl" / "trained"
SHORT_L = SimConfig().sample_time


class Wrapped(Controller):
    """A registered law behind the generic Python path (``Controller.predict`` ->
    ``torque``): the engine cannot see that it is compiled."""

    def __init__(self, name: str) -> None:
        self.inner = make_controller(name)
        super().__init__(self.inner.nominal, self.inner.sim)
        self.state_dim = self.inner.state_dim

    def initial_state(self, n: int) -> np.ndarray:
        return self.inner.initial_state(n)

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        a, new = self.inner.predict(obs, state)
        state[...] = new
        return a * self.sim.tau_max


@pytest.fixture(scope="module")
def episodes() -> list:
    """A dozen test episodes over families and tracks (some lost by some laws)."""
    suite = load_suite(check=False)
    rec = suite.select(split="test", track="recoverable")
    unrec = suite.select(split="test", track="unrecoverable")
    return rec[::len(rec) // 9][:9] + unrec[::len(unrec) // 3][:3]


def _close(a: float, b: float, rel: float) -> bool:
    if a is None or b is None:
        return a is b
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= rel * max(abs(a), abs(b), 1e-300)


@pytest.mark.parametrize("name", registry.names())
def test_compiled_law_equals_its_python_wrapper(name: str, episodes: list) -> None:
    comp = resolve_policy(name)
    assert comp.kind == "compiled"
    py = resolve_policy(Wrapped(name), name=comp.name)
    assert py.kind == "python"
    a = run_compiled([comp], episodes, SHORT)
    b = run_vector(py, episodes, SHORT)
    for x, y in zip(a, b, strict=True):
        assert (x.lost, x.lost_at) == (y.lost, y.lost_at), (x, y)
        for f in FIELDS:
            assert _close(getattr(x, f), getattr(y, f), 1e-9), (name, x.scenario, f)
        assert (x.at_loss is None) == (y.at_loss is None)
        if x.at_loss:
            assert _close(x.at_loss["kinetic_energy"], y.at_loss["kinetic_energy"], 1e-9)


@pytest.mark.parametrize("name", ["anfitsm", "ctc"])
def test_record_itae_star_is_the_environment_return(name: str, episodes: list) -> None:
    for ep in episodes[::3]:
        ret, info, _ = env_return(name, ep.scenario, int(ep.seed))
        for rec in (run_compiled([resolve_policy(name)], [ep], SHORT)[0],
                    run_vector(resolve_policy(Wrapped(name), name="w"), [ep], SHORT)[0]):
            assert abs(rec.itae_star - (-ret)) <= 1e-12 * max(1.0, abs(ret)), (rec, ret)
            assert rec.lost == bool(info["lost"])
            assert rec.itae == pytest.approx(info["ITAE"], rel=1e-12)


@pytest.mark.stored
def test_sb3_agent_equals_evaluate_policy(episodes: list) -> None:
    from stable_baselines3.common.evaluation import evaluate_policy

    run = TRAINED / "ppo_anfitsm_s0"
    pol = resolve_policy(str(run))
    assert pol.kind == "residual" and pol.base == "anfitsm"
    eps = episodes[:3]
    recs = run_vector(pol, eps, SHORT)
    for ep, rec in zip(eps, recs, strict=True):
        env = gym.make(ENV_ID, scenario=ep.scenario, trajectory=SHORT,
                       **{**pol.env_kwargs})
        env.reset(seed=int(ep.seed))
        rewards, _ = evaluate_policy(pol.obj, env, n_eval_episodes=1, deterministic=True,
                                     return_episode_rewards=True)
        env.close()
        assert rec.itae_star * pol.reward_scale == pytest.approx(-rewards[0], rel=1e-6)


class NoPolicy:
    pass


class Broken(Controller):
    """NaN on the second episode of the batch from the 10th period on; the rest finite."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 0))

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        self.calls += 1
        tau = np.zeros((obs.shape[0], 4))
        if self.calls >= 10:
            tau[1] = np.nan
        return tau


class Slam(Broken):
    """Full torque on every actuator: the episodes are lost within their first periods."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.ones((len(observation), 4)), state


class WrongShape(Broken):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 3)), state


def test_bad_policies_get_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(PolicyError, match="neither predict"):
        resolve_policy(NoPolicy())
    bad = tmp_path / "model.zip"
    bad.write_text("not a zip")
    with pytest.raises(PolicyError, match="not an SB3 model"):
        resolve_policy(str(bad))
    (tmp_path / "model.txt").write_text("x")
    with pytest.raises(PolicyError, match="not an SB3 zip"):
        resolve_policy(str(tmp_path / "model.txt"))
    with pytest.raises(PolicyError, match="neither a registered"):
        resolve_policy("no_such_controller")
    with pytest.raises(PolicyError, match="cannot import"):
        resolve_policy("no_such_module_xyz:Thing")


@pytest.mark.stored
def test_observation_space_mismatch_is_named() -> None:
    from stable_baselines3 import PPO

    model = PPO.load(TRAINED / "ppo_anfitsm_s0" / "model.zip", device="cpu")
    with pytest.raises(PolicyError, match="observation space"):
        resolve_policy(model)  # a residual agent without its run directory


def test_a_breaking_policy_fails_its_episodes_only(episodes: list) -> None:
    eps = episodes[:3]
    recs = evaluate(eps, [Broken(), "pid"], progress=False)
    by = {(r.policy, r.scenario): r for r in recs}
    failed = [r for r in recs if r.failed]
    assert len(failed) == 1 and failed[0].scenario == eps[1].id
    assert "non-finite" in failed[0].failure
    assert not by[("Broken", eps[0].id)].failed and not by[("Broken", eps[2].id)].failed
    assert all(not r.failed for r in recs if r.policy != "Broken")
    shape = evaluate(eps[:1], [WrongShape()], progress=False)[0]
    assert shape.failed and "shape (1, 3)" in shape.failure


def test_fidelity_reaches_every_path_and_every_record(episodes: list) -> None:
    """A drive-train level changes the plant for compiled and Python policies alike, the
    records say which, and the two paths still agree on the hi-fi plant."""
    eps = episodes[:2]
    ideal = run_compiled([resolve_policy("ctc")], eps, SHORT)
    comp = run_compiled([resolve_policy("ctc")], eps, SHORT, fidelity="industrial")
    py = run_vector(resolve_policy(Wrapped("ctc"), name="CTC"), eps, SHORT,
                    fidelity="industrial")
    assert {r.fidelity for r in ideal} == {"ideal"}
    assert {r.fidelity for r in comp + py} == {"industrial"}
    for a, b, c in zip(ideal, comp, py, strict=True):
        assert a.itae_star != b.itae_star
        assert _close(b.itae_star, c.itae_star, 1e-9)


def test_bad_fidelity_fails_before_any_work(episodes: list) -> None:
    from schonflies_env.robot.errors import ScenarioError

    with pytest.raises(ScenarioError, match="unknown fidelity level"):
        evaluate(episodes[:1], ["ctc"], fidelity="shiny", progress=False)


def test_trace_vector_runs_the_batch_and_traces_the_rows_asked_for(episodes: list) -> None:
    """trace_vector is run_vector on the whole batch (the same records), with the signals of
    the episodes asked for: for a float64 Python law, whose numbers do not depend on the
    batch, each equals that episode's trace run alone (a batch of one), and a lost episode's
    signals are NaN from its loss on."""
    from baselines.engine.loop import trace_vector

    eps = episodes[:2] + episodes[-2:]
    rows = [3, 0, 2]
    lost = 0
    for pol in (resolve_policy(Wrapped("ctc"), name="CTC"), resolve_policy(Slam())):
        got = trace_vector(pol, eps, SHORT, rows)
        ref = run_vector(pol, eps, SHORT, task=False)
        assert len(got) == len(rows)
        lost += _rows_are_their_episodes(pol, eps, rows, got, ref)
    assert lost == len(rows)  # Slam's
    with pytest.raises(ValueError, match="rows"):
        trace_vector(pol, eps, SHORT, [4])


def _rows_are_their_episodes(pol, eps, rows, got, ref) -> int:
    from baselines.engine.loop import trace_vector

    for i, (rec, tr) in zip(rows, got, strict=True):
        assert _comparable(rec) == _comparable(ref[i])
        alone_rec, alone = trace_vector(pol, [eps[i]], SHORT)[0]
        assert _comparable(alone_rec) == _comparable(rec)
        assert set(tr) == {"t", "joint_error", "torque", "task_error"}
        for k in tr:
            np.testing.assert_array_equal(tr[k], alone[k], err_msg=f"{eps[i].id} {k}")
        end = round(rec.lost_at / SHORT_L) if rec.lost else len(tr["t"])
        assert np.isfinite(tr["joint_error"][:end]).all()
        assert np.isnan(tr["joint_error"][end:]).all()
    return sum(rec.lost for rec, _ in got)


def _comparable(rec) -> dict:
    return {k: v for k, v in rec.to_dict().items() if k != "wall_time"}


def test_the_episode_loop_runs_torch_on_one_thread(episodes) -> None:
    """Inference is on one torch thread whatever the process's count (the same episode on
    every executor), and the count is restored afterwards."""
    import torch as th

    from baselines.engine.loop import run_vector
    from baselines.engine.policies import Policy

    seen = []

    class Probe:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            seen.append(th.get_num_threads())
            return np.zeros((len(obs), 4)), state

    old = th.get_num_threads()
    th.set_num_threads(2)
    try:
        run_vector(Policy("probe", "<probe>", "python", Probe()), episodes[:1], SHORT,
                   task=False)
        assert seen and set(seen) == {1}
        assert th.get_num_threads() == 2
    finally:
        th.set_num_threads(old)


def test_a_users_policies_are_labelled_as_the_user_reads_them() -> None:
    """``module:Object`` specs: the object's ``label``, else its name in the module; two
    instances of one class stay apart without a #2."""
    pols = resolve_policies(["support:SOFT_PD", "support:STIFF_PD", "support:LABELLED_PD",
                             "support:PD400"])
    assert [p.name for p in pols] == ["SOFT_PD", "STIFF_PD", "my PD (kp 300)", "PD400"]
    assert resolve_policy("support:SOFT_PD", name="mine").name == "mine"
