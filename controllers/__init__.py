"""The analytic controllers of the paper behind one SB3-style interface.

    from controllers import make_controller, names
    ctrl = make_controller("anfitsm")               # Table II + tuned gains (controllers.params)
    action, state = ctrl.predict(obs, state, episode_start)

Registered (:mod:`controllers.registry`): ``"anfitsm"`` (ANFITSM-TDE, Eqs. 29, 33-35),
``"hsia"`` (TDC with ρ = 0), ``"jin"`` (TDC with constant ρ), ``"smc"`` (boundary-layer
SMC on the nominal model), ``"ctc"`` (computed torque on the nominal model), and beyond
the paper ``"ismc"`` (integral SMC), ``"pidctc"`` (CTC with integral action) and ``"pid"``
(joint PID with gravity feed-forward).  Every gain lives in :mod:`controllers.params`;
``**overrides`` replace fields of the controller's parameter dataclass (e.g.
``make_controller("ctc", omega_n=40)``,
``make_controller("jin", rho=20)``) or pass the constructor options ``signs`` (TDE laws)
and ``initial_pose`` (model-based laws).  A new controller: its module and one
:func:`~controllers.registry.register` call.  Every law is compiled once, in
:mod:`controllers.kernels`; :func:`baselines.engine.runner.run_suite` runs controllers x scenarios
in one compiled closed loop.
"""

from __future__ import annotations

# Importing a controller module registers it; this order is the tables' order.
# isort: off
from controllers import tdc, smc, ctc, ismc, pidctc, pid  # noqa: F401
# isort: on
from controllers.base import CompiledController, Controller, ModelBasedController, NominalModel
from controllers.ctc import CTC
from controllers.ismc import ISMC
from controllers.pid import PID
from controllers.pidctc import PIDCTC
from controllers.registry import ControllerSpec, make_controller, names, register, spec
from controllers.smc import SMC
from controllers.tdc import TDEController

__all__ = [
    "CTC",
    "ISMC",
    "PID",
    "PIDCTC",
    "SMC",
    "CompiledController",
    "Controller",
    "ControllerSpec",
    "ModelBasedController",
    "NominalModel",
    "TDEController",
    "make_controller",
    "names",
    "register",
    "spec",
]
