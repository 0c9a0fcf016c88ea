"""Injection points of the residual: the acceleration residual inside a time-delay law.

* a_RL = 0 with the acceleration injection is the base alone, bit for bit;
* on a TDE law without feedback (μ = c1 = c2 = ρ = 0: v = Θ̈_d) a constant acceleration
  residual a shifts the joint acceleration by (I - (I - M⁻¹ M̃)^n) a after n periods —
  the TDE loop's own recursion M Θ̈_t = (M - M̃) Θ̈_{t-L} + M̃ (v + a) (controllers/tdc.py),
  i.e. 1:1 in rad/s² once converged, neither cancelled nor scaled by 1/M̃;
* unsaturated, it is the torque residual M̃ α a_RL (the derivation in controllers/tdc.py).
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from support import SHORT

import schonflies_env  # noqa: F401
from controllers.base import NominalModel
from controllers.params import TDEControlParams
from controllers.tdc import TDEController
from schonflies_env.robot.params import HOME_POSE, RobotParams
from schonflies_env.sim.scenario import named_scenario

L = 2e-4


def _episode(base, n: int, action: np.ndarray, **kw) -> np.ndarray:
    env = gym.make("SchonfliesFTC-v0", base=base, **kw)
    obs, _ = env.reset(seed=0)
    out = [obs.copy()]
    for _ in range(n):
        obs, _, term, trunc, _ = env.step(action)
        out.append(obs.copy())
        if term or trunc:
            break
    return np.array(out)


@pytest.mark.parametrize("base", ["anfitsm", "ctc"])
def test_zero_acceleration_residual_is_the_base_alone(base: str) -> None:
    kw = dict(scenario=named_scenario("paper"), trajectory=SHORT)
    alone = _episode(base, 400, np.zeros(4), injection="torque", **kw)
    acc = _episode(base, 400, np.zeros(4), injection="acceleration", **kw)
    assert np.array_equal(alone, acc)


def test_constant_acceleration_residual_shifts_the_joint_acceleration() -> None:
    p = dataclasses.replace(TDEControlParams(), mu=0.0, c1=0.0, c2=0.0, gamma=0.0, rho0=0.0)
    base = TDEController(params=p)
    a = np.array([2.0, 0.0, 0.0, 0.0])  # rad/s² on joint 1 (α = 2, a_RL = e_1)
    kw = dict(scenario="nominal", injection="acceleration", agent_period=1)
    ref = _episode(base, 600, np.array([1.0, 0, 0, 0]), residual_scale=0.0, **kw)
    res = _episode(base, 600, np.array([1.0, 0, 0, 0]), residual_scale=2.0, **kw)
    shift = (np.diff(res[:, 4:8], axis=0) - np.diff(ref[:, 4:8], axis=0)) / L
    M = NominalModel(RobotParams()).evaluate(res[300:301, 0:4], res[300:301, 4:8],
                                             HOME_POSE[None].copy())[0][0]
    A = np.eye(4) - np.linalg.solve(M, p.m_bar * np.eye(4))
    for n in (50, 100, 250, 500):
        predicted = (np.eye(4) - np.linalg.matrix_power(A, n)) @ a
        assert np.abs(shift[n] - predicted).max() < 0.05 * a[0], (n, shift[n], predicted)
    # a torque residual of the same reach would act through the plant's inertia alone at
    # the first period: the TDE is what turns the offset into an acceleration of a
    assert shift[500, 0] > 0.85 * a[0]


def test_acceleration_residual_equals_the_torque_residual_unsaturated() -> None:
    """Unsaturated, v + a inside the law equals the torque residual M̃ a (tdc.py)."""
    kw = dict(scenario="paper_nofault", trajectory=SHORT)
    a_rl = np.array([0.5, -0.3, 0.2, 0.8])
    acc = _episode("anfitsm", 300, a_rl, injection="acceleration", residual_scale=10.0, **kw)
    tq = _episode("anfitsm", 300, a_rl, injection="torque",
                  residual_scale=10.0 * TDEControlParams().m_bar / 30.0, **kw)
    assert acc.shape == tq.shape
    np.testing.assert_allclose(acc, tq, rtol=1e-7, atol=1e-9)


def test_acceleration_needs_a_law_with_one() -> None:
    with pytest.raises(ValueError, match="injection"):
        gym.make("SchonfliesFTC-v0", base="ctc", injection="thrust")
    with pytest.raises(ValueError, match="injection"):
        gym.make("SchonfliesFTC-v0", base="none", injection="acceleration")
