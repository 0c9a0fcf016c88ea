"""The baselines with integral action (integral SMC, PID-CTC, joint PID + gravity):
they track, and their integral removes a constant bias's steady-state error where the
version without it cannot.  (predict == run_suite for every registered law, these
included: tests/baselines/test_runner.py.)"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines.engine.runner import run_suite
from controllers import make_controller
from controllers.params import ISMCParams, PIDCTCParams, PIDParams
from controllers.pidctc import pidctc_gains
from schonflies_env.robot.errors import ParameterError
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.scenario import named_scenario
from schonflies_env.task.trajectory import TrajectoryConfig

INTEGRAL = ("ismc", "pidctc", "pid")


def test_each_tracks_the_default_reference_on_the_nominal_plant() -> None:
    res = run_suite({n: make_controller(n) for n in INTEGRAL}, [named_scenario("nominal")],
                    logs=("obs",), progress=False)
    for n in INTEGRAL:
        obs = res.logs["obs"][n][:, 0]
        e = np.abs(obs[:, 0:4] - obs[:, 8:12])
        assert np.isnan(res.loss_time[res.controllers.index(n), 0]), n
        assert np.nanmax(e) < 0.02, (n, np.nanmax(e))  # 1.1 degrees on the whole path


# A constant 0.5 N m bias on every actuator from 0.05 s, the robot at rest on the path's end
# for 1.5 s: steady state, where only an integral can cancel the offset.  (0.5 N m: the tuned
# CTC/PID-CTC stiffness along the light direction of M̂, ω_n² λmin(M̂) ≈ 6 N m/rad at
# ω_n = 14, keeps the offset inside the 0.2 rad loss bound.)
BIAS = dataclasses.replace(named_scenario("nominal"), name="bias",
                           faults=tuple(Fault(i, "bias", onset=0.05, magnitude=0.5)
                                        for i in range(4)))
REST = TrajectoryConfig(motion_time=0.3, dwell_start=0.05, dwell_end=1.5)


@pytest.mark.parametrize("with_i, without_i", [
    ("ismc", "smc"), ("pidctc", "ctc"), ("pid", "pid_noi")])
def test_integral_removes_a_constant_bias(with_i: str, without_i: str) -> None:
    ctrls = {with_i: make_controller(with_i)}
    if without_i == "pid_noi":
        # the structure, not the tuned gains (which change with every re-tuning): a damped
        # PD (K_p = 643, K_d = 17, the first tuning's) with K_p/K_i = 0.13 s, against K_i = 0
        pd = {"kp": 643.0, "kd": 17.0}
        ctrls[with_i] = make_controller("pid", ki=5000.0, **pd)
        ctrls[without_i] = make_controller("pid", ki=0.0, **pd)
    elif without_i == "smc":  # same λ, k, Φ_b as the integral SMC
        p = ISMCParams()
        ctrls[without_i] = make_controller("smc", lam=p.lam, k=p.k, boundary=p.boundary)
    else:  # CTC with PID-CTC's proportional and derivative poles
        ctrls[without_i] = make_controller("ctc", omega_n=PIDCTCParams().omega_n)
    res = run_suite(ctrls, [BIAS], trajectory=REST, logs=("obs",), progress=False)
    final = {}
    for n in ctrls:
        obs = res.logs["obs"][n][:, 0]
        ok = np.isfinite(obs[:, 0])
        assert ok.all(), n
        final[n] = np.abs(obs[-1, 0:4] - obs[-1, 8:12]).max()
    assert final[without_i] > 1e-4, final  # the bias leaves a visible offset
    assert final[with_i] < 0.02 * final[without_i], final


def test_pidctc_gains_place_the_poles() -> None:
    """K_p, K_d, K_i are the coefficients of (p² + 2ζω_n p + ω_n²)(p + ω_i): checked on the
    polynomial for the stored gains (the tuned ω_i = ω_n with ζ = 1 is a triple pole, whose
    numerical roots are only good to ~eps^(1/3)), and on the roots for distinct poles."""
    distinct = dataclasses.replace(PIDCTCParams(), omega_n=20.0, omega_i=4.0)
    for p in (PIDCTCParams(), distinct):
        kp, kd, ki = pidctc_gains(p)
        want = np.polymul([1.0, 2 * p.zeta * p.omega_n, p.omega_n**2], [1.0, p.omega_i])
        np.testing.assert_allclose([1.0, kd, kp, ki], want, rtol=1e-12)
    p = distinct
    kp, kd, ki = pidctc_gains(p)
    roots = np.roots([1.0, kd, kp, ki])
    poles = np.concatenate([np.roots([1.0, 2 * p.zeta * p.omega_n, p.omega_n**2]),
                            [-p.omega_i]])
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(poles), rtol=1e-6,
                               atol=1e-6)


def test_params_reject_negative_gains() -> None:
    with pytest.raises(ParameterError):
        PIDParams(kp=-1.0)
    with pytest.raises(ParameterError):
        ISMCParams(boundary=0.0)
