"""The compiled suite runner equals predict + env.step on gym.make("SchonfliesFTC-v0")."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from support import SHORT

from baselines.engine.runner import run_suite
from controllers.fdi import TDEResidual
from controllers.params import TuningParams
from controllers.registry import make_controller, names
from schonflies_env import ENV_ID
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.scenario import Scenario, named_scenario
from schonflies_env.task.metrics import effort_measures

TOL = 1e-12


def scenarios() -> list[Scenario]:
    """The paper's plant without fault (noise-free and with sensor noise), Eq. 44 early, and
    a stuck actuator: the last two lose every controller on this short reference."""
    tp = TuningParams()
    paper, nofault = named_scenario("paper"), named_scenario("paper_nofault")
    noisy = dataclasses.replace(nofault, name="nofault_noisy", noise_theta=tp.noise_theta,
                                noise_theta_dot=tp.noise_theta_dot, seed=5)
    early = dataclasses.replace(paper, name="early",
                                faults=tuple(dataclasses.replace(f, onset=0.1)
                                             for f in paper.faults))
    stuck = dataclasses.replace(paper, name="stuck",
                                faults=(Fault(0, "stuck", onset=0.08, magnitude=-1.0),
                                        Fault(2, "loss_of_effectiveness", onset=0.08,
                                              magnitude=0.9)))
    return [nofault, noisy, early, stuck]


def env_episode(ctrl, sc: Scenario) -> dict:
    env = gym.make(ENV_ID, scenario=sc, trajectory=SHORT)
    obs, _ = env.reset(seed=0)
    state, start, k = None, True, 0
    torques = [np.zeros(4)]
    while True:
        a, state = ctrl.predict(obs, state, np.array([start]))
        start = False
        obs, _, term, trunc, info = env.step(a)
        k += 1
        torques.append(info["torque"] if not term else np.full(4, np.nan))
        if term or trunc:
            break
    env.close()
    t = np.arange(len(torques)) * 2e-4
    eff = effort_measures(t, np.array(torques), 30.0)
    steps = k if term else len(torques) - 1
    return {"ITAE": info["ITAE"], "ITASE": info["ITASE"], "IASE": info["IASE"],
            "lost_at": k * 2e-4 if term else None,
            "mean_dtau": float(np.max(eff["tv"]) / max(steps - 1, 1)),
            "time_at_limit": float(np.max(eff["time_at_limit"]))}


@pytest.fixture(scope="module")
def suite():
    ctrls = {n: make_controller(n) for n in names()}
    return run_suite(ctrls, scenarios(), trajectory=SHORT, progress=False,
                     residual=TDEResidual(), logs=("torque", "residual"))


def test_suite_equals_env_loop(suite) -> None:
    recs = {(r["controller"], r["scenario"]): r for r in suite.records()}
    lost = kept = 0
    for n in names():
        for sc in scenarios():
            want = env_episode(make_controller(n), sc)
            got = recs[(n, sc.name)]
            for key in ("ITAE", "ITASE", "IASE", "mean_dtau", "time_at_limit"):
                assert abs(got[key] - want[key]) <= TOL * max(1.0, abs(want[key])), \
                    (n, sc.name, key, got[key], want[key])
            if want["lost_at"] is None:
                kept += 1
                assert got["lost_at"] is None
            else:
                lost += 1
                assert abs(got["lost_at"] - want["lost_at"]) < 1e-12
    assert lost > 0 and kept > 0  # both paths are exercised


def test_suite_residual_equals_offline_replay(suite) -> None:
    """The online residual (Eq. 42) in the loop equals TDEResidual on the env's
    observations (noisy fault-free episode of ANFITSM-TDE)."""
    sc = scenarios()[1]
    env = gym.make(ENV_ID, scenario=sc, trajectory=SHORT)
    obs, _ = env.reset(seed=0)
    ctrl, state, seq = make_controller("anfitsm"), None, [obs]
    while True:
        a, state = ctrl.predict(obs, state)
        obs, _, term, trunc, _ = env.step(a)
        seq.append(obs)
        if term or trunc:
            break
    raw, filt = TDEResidual().run(np.array(seq)[:, None, :])
    k = len(seq) - 1 if term else len(seq)  # a lost episode's last sample is not logged
    got = suite.logs["residual"]["anfitsm"][:, 1]
    np.testing.assert_allclose(got[:k], filt[:k, 0], rtol=TOL, atol=TOL)
    np.testing.assert_allclose(suite.logs["residual_raw"]["anfitsm"][:k, 1], raw[:k, 0],
                               rtol=TOL, atol=TOL)
    assert np.isnan(got[k:]).all()


def test_threaded_chunks_equal_one_thread() -> None:
    """Cut into one chunk per thread, the batch gives the same numbers bit for bit."""
    from baselines.engine.runner import run_rows

    scs = scenarios() * 10
    ctrls = ([make_controller(n) for n in names()] * len(scs))[:len(scs)]
    one = run_rows(ctrls, scs, trajectory=SHORT, n_threads=1, logs=("torque",))
    two = run_rows(ctrls, scs, trajectory=SHORT, n_threads=2, logs=("torque",))
    np.testing.assert_array_equal(one.criteria, two.criteria)
    np.testing.assert_array_equal(one.lost_step, two.lost_step)
    np.testing.assert_array_equal(one.logs["torque"], two.logs["torque"])


@pytest.mark.parametrize("level", ["industrial", "worn"])
def test_suite_at_a_fidelity_equals_env_loop(level) -> None:
    """The suite runner's closed loop on a drive train (run_suite(..., fidelity=level), and
    per episode through the scenario) equals predict + env.step on gym.make(...,
    fidelity=level), and differs from the ideal plant."""
    from baselines.engine.runner import run_rows

    scs = scenarios()[:3]
    ctrls = {n: make_controller(n) for n in ("anfitsm", "ctc")}
    res = run_suite(ctrls, scs, trajectory=SHORT, progress=False, fidelity=level)
    per_episode = run_rows([make_controller("anfitsm")] * 3,
                           [dataclasses.replace(s, fidelity=level) for s in scs],
                           trajectory=SHORT)
    np.testing.assert_array_equal(per_episode.criteria[:, 0], res.itae[0])
    ideal = run_suite(ctrls, scs, trajectory=SHORT, progress=False)
    assert np.all(np.abs(res.itae - ideal.itae) > 1e-9 * ideal.itae)
    for i, n in enumerate(ctrls):
        for j, sc in enumerate(scs):
            env = gym.make(ENV_ID, scenario=sc, trajectory=SHORT, fidelity=level)
            obs, _ = env.reset(seed=0)
            ctrl, state, start = make_controller(n), None, True
            while True:
                a, state = ctrl.predict(obs, state, np.array([start]))
                start = False
                obs, _, term, trunc, info = env.step(a)
                if term or trunc:
                    break
            assert abs(res.itae[i, j] - info["ITAE"]) <= TOL * max(1.0, info["ITAE"])
