"""Controllers: tracking, the sign slip of Eq. 35, the TDE estimate (Eq. 34), anti-windup,
and the SB3 policy contract."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from support import MEDIUM

import schonflies_env  # noqa: F401  (registers the environment)
from baselines.rollout import Row, rollout
from controllers import make_controller
from controllers.registry import names
from controllers.tdc import TDEController, sig
from schonflies_env.robot.dynamics import forward_dynamics
from schonflies_env.robot.params import ParameterError, SimConfig
from schonflies_env.sim.faults import paper_faults
from schonflies_env.sim.scenario import named_scenario
from schonflies_env.task import observation as O
from schonflies_env.task.episode import EpisodeBatch

CONTROLLER_NAMES = names()
"""A 1.2 s version of the reference (same path, faster): enough for the physics tested."""
TDE_FAMILY = ("anfitsm", "hsia", "jin")


# ----------------------------------------------------------------------------- construction


def test_make_controller_names_and_errors():
    for name in CONTROLLER_NAMES:
        c = make_controller(name)
        assert c.state_dim > 0
        assert c.initial_state(3).shape == (3, c.state_dim)
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pd")
    with pytest.raises(ValueError, match="unknown override"):
        make_controller("ctc", rho=3.0)
    with pytest.raises(ValueError, match="constant rho"):
        make_controller("jin", gamma=1e5)
    with pytest.raises(ParameterError):
        make_controller("anfitsm", r1=7.0, r2=9.0)  # r1/r2 < 1 violates Eq. 29
    with pytest.raises(ValueError, match="signs"):
        make_controller("anfitsm", signs="upside-down")


def test_special_cases_of_eq35():
    """Hsia = rho 0 without adaptation, Jin = constant rho (Section 6.1)."""
    h, j = make_controller("hsia"), make_controller("jin", rho=7.0)
    assert isinstance(h, TDEController) and isinstance(j, TDEController)
    assert h.params.gamma == 0.0 and h.params.rho0 == 0.0
    assert j.params.gamma == 0.0 and j.params.rho0 == 7.0
    assert make_controller("anfitsm").params.gamma > 0.0


def test_sig_is_sign_preserving_and_odd():
    x = np.array([-2.0, -0.5, 0.0, 0.5, 2.0])
    for a in (9 / 7, 1.5):
        y = sig(x, a)
        assert np.all(np.isfinite(y))
        np.testing.assert_allclose(y, -sig(-x, a))
        np.testing.assert_allclose(np.abs(y), np.abs(x) ** a)
        assert np.all(np.sign(y) == np.sign(x))


# ----------------------------------------------------------------------------- tracking


@pytest.mark.slow
def test_every_controller_tracks_the_default_reference_on_the_nominal_plant():
    """Nominal plant (= the controllers' model), no fault, no noise, the default 3.5 s path.

    Bounds: the model-based laws (exact model here) to 1e-4 rad; the TDE laws to 1e-2 rad,
    because at t = 0 they have no estimate of gravity (τ_{t-L} = 0, Eq. 34) and the robot
    sags until the TDE loop (time constant ~L λ(M)/M̃ ≈ 30 ms) has caught up.  At rest at
    the end every law must be within 1e-3 rad.
    """
    ctrls = {n: make_controller(n) for n in CONTROLLER_NAMES}
    nom = named_scenario("nominal")
    log = rollout(ctrls, [Row(n, nom) for n in CONTROLLER_NAMES], record=("true",),
                  log_states=False)
    e = log.true[:, :, :4] - log.reference["theta_d"][:, None, :]
    for i, n in enumerate(CONTROLLER_NAMES):
        assert log.lost_step[i] == -1, n
        bound = 1e-2 if n in TDE_FAMILY else 1e-4
        assert np.abs(e[:, i]).max() < bound, n
        assert np.abs(e[-1, i]).max() < 1e-3, n


def test_printed_signs_of_eq35_diverge_and_fixed_signs_converge():
    """Eq. 35 as printed (feedback with "+") is unstable; the fixed signs give Ṡ = -ρS."""
    ctrls = {"fixed": make_controller("anfitsm"),
             "printed": make_controller("anfitsm", signs="printed")}
    nom = named_scenario("nominal")
    log = rollout(ctrls, [Row("fixed", nom), Row("printed", nom)], trajectory=MEDIUM,
                  record=("true",), error_bound=0.2)
    e = log.true[:, :, :4] - log.reference["theta_d"][:, None, :]
    assert log.lost_step[0] == -1 and np.nanmax(np.abs(e[:, 0])) < 1e-2
    # printed: |e| leaves the 0.2 rad bound, within the first 0.5 s
    assert 0 < log.lost_step[1] * SimConfig().sample_time < 0.5
    growth = np.abs(e[: log.lost_step[1], 1]).max(axis=1)
    assert growth[-1] > 100 * growth[50]


def test_tde_estimate_tracks_the_true_lumped_dynamics():
    """Ĥ of Eq. 34 vs the true H = τ - M̃ Θ̈ (Eq. 28) under uncertainty and the Eq. 44 fault.

    The true Θ̈ comes from the plant's forward dynamics at the true state with the torque
    the faulty actuators delivered.  Bound: |Ĥ - H| ≤ 0.2 N m from t = 0 (the first sample
    has no previous one) and ≤ 2 % of max|H| after 50 ms, the fault's onset included.
    """
    sc = dataclasses.replace(named_scenario("paper"), faults=paper_faults(onset=0.6))
    c = make_controller("anfitsm")
    b = EpisodeBatch([sc], trajectory=MEDIUM)
    b.reset()
    state = c.initial_state(1)
    K = b.k_end
    h_hat, X, tau, delivered = (np.zeros((K, 4)), np.zeros((K, 8)), np.zeros((K, 4)),
                                np.zeros((K, 4)))
    for k in range(K):
        h_hat[k] = c.tde_estimate(b.obs, state)[0]
        a, state = c.predict(b.obs, state)
        X[k] = b.plant.state[0]
        b.step(a)
        tau[k], delivered[k] = b.plant.torque[0, :4], b.plant.torque[0, 4:]
    _, thdd = forward_dynamics(sc.plant_params(b.nominal), X[:, :4], X[:, 4:], delivered)
    h_true = tau - c.params.m_bar * thdd
    err = np.abs(h_hat - h_true)
    t = np.arange(K) * b.sim.sample_time
    assert np.abs(h_true).max() > 10.0  # the fault is in H
    assert err.max() < 0.2
    assert np.all(err[t > 0.05].max(axis=0) < 0.02 * np.abs(h_true).max(axis=0))


def test_anti_windup_bounds_rho_when_the_fault_is_not_compensable():
    """With τ_max = 12 N m the Eq. 44 fault (~23 N m on actuator 2) cannot be compensated.

    With Table II's ϑ = 8e5 (and γ = 1e6) Eq. 33 as printed winds ρ up by orders of
    magnitude; with the cap and conditional integration ρ stays at most ρ_max.  Both runs
    end cleanly (no NaN, no exception).
    """
    sim = SimConfig(tau_max=12.0)
    table2 = {"vartheta": 8e5, "gamma": 1e6, "rho_max": 5.0}
    ctrls = {"aw": make_controller("anfitsm", sim=sim, **table2),
             "printed": make_controller("anfitsm", sim=sim, **{**table2, "rho_max": np.inf},
                                        freeze=False)}
    sc = dataclasses.replace(named_scenario("paper"), faults=paper_faults(onset=0.3))
    log = rollout(ctrls, [Row("aw", sc), Row("printed", sc)], sim=sim, trajectory=MEDIUM,
                  record=("torque",))
    rho_aw = np.nanmax(log.ctrl_state["aw"][:, 0, 8:12])
    rho_raw = np.nanmax(log.ctrl_state["printed"][:, 0, 8:12])
    assert np.nanmax(np.abs(log.torque)) <= sim.tau_max
    assert np.nanmax(np.abs(log.torque[:, 0, 1])) == sim.tau_max  # it did saturate
    assert rho_aw <= table2["rho_max"]
    assert rho_raw > 20 * table2["rho_max"]
    for i, name in enumerate(("aw", "printed")):  # finite up to the end or to the loss
        end = log.lost_step[i] - 1 if log.lost_step[i] >= 0 else len(log.ctrl_state[name])
        assert end > 0
        assert np.isfinite(log.ctrl_state[name][:end, 0, 8:12]).all(), name


# ----------------------------------------------------------------------------- interface


def _obs_batch(n: int, seed: int = 0) -> np.ndarray:
    """Plausible observations near the reference start pose."""
    rng = np.random.default_rng(seed)
    b = EpisodeBatch([named_scenario("nominal")], trajectory=MEDIUM)
    o = np.repeat(b.reset(), n, axis=0)
    o[:, O.THETA] += rng.normal(0.0, 1e-3, (n, 4))
    o[:, O.THETA_DOT] += rng.normal(0.0, 1e-2, (n, 4))
    o[:, O.TAU_PREV] = rng.normal(0.0, 1.0, (n, 4))
    return o


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_predict_batched_equals_row_by_row(name):
    c = make_controller(name)
    obs = _obs_batch(5)
    a0, s0 = c.predict(obs)
    assert a0.shape == (5, 4) and s0.shape == (5, c.state_dim)
    assert np.all(np.abs(a0) <= 1.0)
    obs2 = obs.copy()
    obs2[:, O.THETA_DOT] += 1e-3
    obs2[:, O.TIME] += SimConfig().sample_time
    a1, s1 = c.predict(obs2, s0, np.zeros(5, dtype=bool))
    for i in range(5):
        b0, r0 = c.predict(obs[i])
        assert b0.shape == (4,)
        np.testing.assert_allclose(b0, a0[i], rtol=1e-12, atol=1e-14)
        b1, _ = c.predict(obs2[i], r0)
        np.testing.assert_allclose(b1, a1[i], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_predict_memory_contract(name):
    c = make_controller(name)
    obs = _obs_batch(4, seed=1)
    _, s0 = c.predict(obs)
    s_before = s0.copy()
    _, s1 = c.predict(obs, s0, np.zeros(4, dtype=bool))
    np.testing.assert_array_equal(s0, s_before)  # the caller's state is never modified
    # episode_start resets exactly those rows to a fresh memory
    start = np.array([True, False, True, False])
    a_r, s_r = c.predict(obs, s1, start)
    a_fresh, s_fresh = c.predict(obs)
    a_cont, s_cont = c.predict(obs, s1, np.zeros(4, dtype=bool))
    np.testing.assert_allclose(a_r[start], a_fresh[start])
    np.testing.assert_allclose(s_r[start], s_fresh[start])
    np.testing.assert_allclose(a_r[~start], a_cont[~start])
    # deterministic
    np.testing.assert_array_equal(c.predict(obs, s1)[0], c.predict(obs, s1)[0])
    with pytest.raises(ValueError, match="state must have shape"):
        c.predict(obs, s1[:2])
    with pytest.raises(ValueError, match="episode_start"):
        c.predict(obs, s1, np.zeros(3, dtype=bool))
    with pytest.raises(ValueError, match="observation"):
        c.predict(obs[:, :20])


def test_sb3_evaluate_policy_accepts_every_analytic_controller():
    from stable_baselines3.common.evaluation import evaluate_policy

    traj = MEDIUM
    env = gym.make("SchonfliesFTC-v0", scenario="nominal", trajectory=traj)
    ctrls = {n: make_controller(n) for n in CONTROLLER_NAMES}
    log = rollout(ctrls, [Row(n, named_scenario("nominal")) for n in CONTROLLER_NAMES],
                  trajectory=traj, record=(), log_states=False)
    for i, name in enumerate(CONTROLLER_NAMES):
        mean, _ = evaluate_policy(ctrls[name], env, n_eval_episodes=1, deterministic=True,
                                  warn=False)
        # SB3 sums the rewards in float32: the same episode as the batched rollout
        # to float32 precision; return = -ITAE
        assert log.lost_step[i] == -1, name
        np.testing.assert_allclose(mean, -log.criteria[i, 0], rtol=1e-5, err_msg=name)
    env.close()


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_a_large_batch_split_over_threads_gives_the_same_bits(name, monkeypatch) -> None:
    """predict splits a batch of >= 2 x PARALLEL_MIN_ROWS rows over numba's threads; the
    rows are independent, so the result equals one call on the whole batch."""
    import controllers.base as base

    rng = np.random.default_rng(1)
    obs = np.zeros((2 * base.PARALLEL_MIN_ROWS + 7, O.OBS_DIM))
    obs[:, O.THETA] = [0.3, 0.5, 0.3, 0.02]
    obs[:, O.THETA_D] = obs[:, O.THETA] + 1e-3 * rng.standard_normal((obs.shape[0], 4))
    obs[:, O.THETA_DOT] = 1e-2 * rng.standard_normal((obs.shape[0], 4))
    off = rng.standard_normal((obs.shape[0], 4))  # the acceleration residual's path too
    ctrl = make_controller(name)
    split = ctrl.predict(obs)
    split_off = ctrl.predict(obs, accel_offset=off)
    monkeypatch.setattr(base, "PARALLEL_MIN_ROWS", 10**9)
    whole = ctrl.predict(obs)
    whole_off = ctrl.predict(obs, accel_offset=off)
    assert np.array_equal(split[0], whole[0]) and np.array_equal(split[1], whole[1])
    assert np.array_equal(split_off[0], whole_off[0])
    assert np.array_equal(split_off[1], whole_off[1])
    assert not np.array_equal(split_off[0], split[0])
