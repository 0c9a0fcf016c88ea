"""The controllers and the FDI residual reproduce their recorded reference traces.

tests/controllers/data/controller_traces.npz was written by
tests/controllers/record_reference_traces.py from the
numpy implementations of the laws (ANFITSM-TDE Eqs. 29, 33-35, Hsia, Jin, SMC, CTC, the
residual of Eq. 42) before they were compiled; the one implementation now in
:mod:`controllers.kernels` must agree to 1e-12.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers import registry
from controllers.fdi import TDEResidual
from controllers.registry import make_controller

DATA = np.load(Path(__file__).parent / "data" / "controller_traces.npz")
pytestmark = pytest.mark.stored
"""Reads stored files: also run in the perturbed-math lane (baselines.engine.portability)."""
TOL = 1e-12
VARIANTS = {
    "anfitsm_printed": {"signs": "printed"},
    "anfitsm_slow": {"gamma": 300.0, "rho_max": float("inf"), "leak": 0.5},
}
LOOP_AT_RECORDING = {"m_bar": 0.003, "mu": 10.0, "c1": 7.0, "c2": 6.0}  # Table II's
RECORDED = {  # the shipped gains when the traces were recorded from the numpy laws, whole
    "anfitsm": {**LOOP_AT_RECORDING, "vartheta": 8e5, "gamma": 1e6, "rho_max": 5.0},
    "hsia": dict(LOOP_AT_RECORDING),
    "jin": {**LOOP_AT_RECORDING, "rho": 5.0},
    "smc": {"lam": 20.0, "k": 30.0, "boundary": 2.0},
    "ctc": {"omega_n": 20.0, "zeta": 1.0},
}
"""The traces are the numpy implementations' (they predate the compiled laws), so they are
replayed with the gains of that time; the laws added since (integral SMC, PID-CTC, PID) had
no numpy version and are checked by physics (test_integral.py) and against the env
(test_runner.py) instead."""
CASES = [(n, n, ov) for n, ov in RECORDED.items()] + [
    (key, "anfitsm", {**RECORDED["anfitsm"], **ov}) for key, ov in VARIANTS.items()]


def _replay(ctrl, obs: np.ndarray, restart: int, rows=slice(None)):
    acts, states = [], []
    state = None
    for k in range(obs.shape[0]):
        o = obs[k, rows]
        start = np.full(np.atleast_2d(o).shape[0], k == restart)
        a, state = ctrl.predict(o, state, start)
        acts.append(a)
        states.append(state)
    return np.stack(acts), np.stack(states)


def test_every_paper_controller_has_a_trace() -> None:
    assert {"anfitsm", "hsia", "jin", "smc", "ctc"} <= set(registry.names())
    assert {c[0] for c in CASES} >= set(RECORDED)


@pytest.mark.parametrize(("key", "name", "overrides"), CASES)
def test_controller_reproduces_trace(key: str, name: str, overrides: dict) -> None:
    obs, restart = DATA["obs"], int(DATA["restart"])
    a, s = _replay(make_controller(name, **overrides), obs, restart)
    np.testing.assert_allclose(a, DATA[f"{key}_action"], rtol=TOL, atol=TOL)
    np.testing.assert_allclose(s, DATA[f"{key}_state"], rtol=TOL, atol=TOL)


@pytest.mark.parametrize("row", [0, 2])
def test_single_observation_matches_batch(row: int) -> None:
    """One environment (obs (OBS_DIM,)) runs the same law as a row of the batch."""
    obs, restart = DATA["obs"], int(DATA["restart"])
    for key, name, ov in CASES[:5]:
        a, s = _replay(make_controller(name, **ov), obs, restart, rows=row)
        np.testing.assert_allclose(a, DATA[f"{key}_action"][:, row], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(s[:, 0], DATA[f"{key}_state"][:, row], rtol=TOL, atol=TOL)


def test_fdi_residual_reproduces_trace() -> None:
    obs = DATA["obs"]
    res = TDEResidual()
    state = res.initial_state(obs.shape[1])
    for k in range(obs.shape[0]):
        r, f = res.update(obs[k], state)
        np.testing.assert_allclose(r, DATA["fdi_raw"][k], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(f, DATA["fdi_filtered"][k], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(state, DATA["fdi_state"][k], rtol=TOL, atol=TOL)


def test_a_subclass_overriding_torque_is_honoured() -> None:
    """predict of a subclass that changes torque() goes through the override (and the
    compiled suite runner refuses it)."""
    from baselines.engine.runner import compiled
    from controllers.tdc import TDEController

    class Doubled(TDEController):
        def torque(self, obs, state):
            return 2.0 * super().torque(obs, state)

    obs = DATA["obs"][5, 0]
    a, _ = Doubled().predict(obs)
    b, _ = make_controller("anfitsm").predict(obs)
    np.testing.assert_allclose(a, np.clip(2.0 * b, -1.0, 1.0), rtol=1e-15, atol=0.0)
    assert not compiled(Doubled()) and compiled(make_controller("anfitsm"))
