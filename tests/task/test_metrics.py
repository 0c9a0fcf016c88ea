"""Eq. 45 criteria and the effort/chattering measures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support import MEDIUM

from baselines.rollout import Row, rollout
from controllers import make_controller
from schonflies_env.sim.faults import paper_faults
from schonflies_env.sim.scenario import named_scenario
from schonflies_env.task.metrics import criteria_table, effort_measures, error_criteria


def test_criteria_of_a_constant_error_in_closed_form():
    """e_k = c for k >= 1: ITAE = c L^2 K(K+1)/2, ITASE = c^2 L^2 K(K+1)/2, IASE = c^2 K L."""
    L, K, c = 2e-4, 1000, 0.01
    t = np.arange(K + 1) * L
    e = np.full((K + 1, 4), c)
    e[0] = 123.0  # sample 0 is not used (right-endpoint rule)
    e[:, 1] = -c  # the sign does not matter
    out = error_criteria(t, e)
    s = L * L * K * (K + 1) / 2
    np.testing.assert_allclose(out["ITAE"], c * s, rtol=1e-12)
    np.testing.assert_allclose(out["ITASE"], c * c * s, rtol=1e-12)
    np.testing.assert_allclose(out["IASE"], c * c * K * L, rtol=1e-12)
    tab = criteria_table(t, e, e)
    assert tab["joint"]["ITAE"]["total"] == pytest.approx(4 * c * s)
    assert tab["task"]["IASE"]["position"] == pytest.approx(3 * c * c * K * L)
    assert tab["task"]["ITAE"]["psi"] == pytest.approx(c * s)


def test_metrics_agree_with_the_environment_and_skip_a_lost_tail():
    """Same discretisation as EpisodeBatch: a completed run and a lost one (CTC, Eq. 44)."""
    sc = dataclasses.replace(named_scenario("paper"), faults=paper_faults(onset=0.3))
    ctrls = {"jin": make_controller("jin"), "ctc": make_controller("ctc", omega_n=5.0)}
    log = rollout(ctrls, [Row("jin", sc), Row("ctc", sc)], trajectory=MEDIUM,
                  record=("true", "task_error"), log_states=False)
    assert log.lost_step[0] == -1 and log.lost_step[1] > 0  # the weak CTC is lost
    for i in range(2):
        e = log.true[:, i, :4] - log.reference["theta_d"]
        tab = criteria_table(log.t, e, log.task_error[:, i])
        mine = [tab["joint"][c]["total"] for c in ("ITAE", "ITASE", "IASE")]
        np.testing.assert_allclose(mine, log.criteria[i], rtol=1e-10)


def test_effort_measures_of_a_known_signal():
    L = 1e-3
    t = np.arange(11) * L
    tau = np.zeros((11, 4))
    tau[1:, 0] = [1, -1, 1, -1, 1, -1, 1, -1, 1, -1]  # square wave: TV = 9 * 2
    tau[1:, 1] = 30.0  # at the limit all along
    tau[1:, 2] = np.linspace(0.0, 9.0, 10)  # ramp: TV = 9
    tau[0] = 99.0  # sample 0 (before the first command) is not used
    m = effort_measures(t, tau, tau_max=30.0)
    np.testing.assert_allclose(m["tv"], [18.0, 0.0, 9.0, 0.0])
    np.testing.assert_allclose(m["rms"][:2], [1.0, 30.0])
    np.testing.assert_allclose(m["time_at_limit"], [0.0, 10 * L, 0.0, 0.0])
    np.testing.assert_allclose(m["peak"], [1.0, 30.0, 9.0, 0.0])
    np.testing.assert_allclose(m["tv_rate"], m["tv"] / (10 * L))
    tau[6:, 3] = np.nan  # lost after 5 commands
    tau[1:6, 3] = 2.0
    m = effort_measures(t, tau, tau_max=30.0)
    assert m["rms"][3] == pytest.approx(2.0) and m["tv"][3] == 0.0


def test_bad_inputs_raise():
    t = np.arange(5) * 0.1
    with pytest.raises(ValueError):
        error_criteria(t, np.zeros((4, 4)))
    with pytest.raises(ValueError):
        error_criteria(np.array([0.0, 0.1, 0.3, 0.4, 0.5]), np.zeros((5, 4)))
    with pytest.raises(ValueError):
        effort_measures(t, np.zeros((5, 4)), tau_max=0.0)
