"""The analytic controllers of the paper behind one SB3-style interface.

    from controllers import make_controller, CONTROLLER_NAMES
    ctrl = make_controller("anfitsm")               # Table II + tuned gains (params.py)
    action, state = ctrl.predict(obs, state, episode_start)

Names: ``"anfitsm"`` (ANFITSM-TDE, Eqs. 29, 33-35), ``"hsia"`` (TDC with ρ = 0),
``"jin"`` (TDC with constant ρ), ``"smc"`` (boundary-layer SMC on the nominal model),
``"ctc"`` (computed torque on the nominal model).  Every gain lives in the
"Controllers" section of :mod:`schonflies_env.robot.params`; ``**overrides`` replace fields of
the controller's parameter dataclass (e.g. ``make_controller("ctc", omega_n=40)``,
``make_controller("jin", rho=20)``) or pass the constructor options ``signs``
(TDE laws) and ``initial_pose`` (model-based laws).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from controllers.base import Controller, NominalModel
from controllers.ctc import CTC
from controllers.params import CTCParams, JinParams, SMCParams, TDEControlParams
from controllers.smc import SMC
from controllers.tdc import TDEController, hsia_params, jin_params
from schonflies_env.robot.params import RobotParams, SimConfig

CONTROLLER_NAMES = ("anfitsm", "hsia", "jin", "smc", "ctc")

LABELS = {
    "anfitsm": "ANFITSM-TDE",
    "hsia": "Hsia TDC",
    "jin": "Jin TDC",
    "smc": "SMC",
    "ctc": "CTC",
}


def _split(cls: type, overrides: dict[str, Any], extra: tuple[str, ...]) -> tuple[dict, dict]:
    names = {f.name for f in dataclasses.fields(cls)}
    fields_, kwargs = {}, {}
    for k, v in overrides.items():
        if k in names:
            fields_[k] = v
        elif k in extra:
            kwargs[k] = v
        else:
            raise ValueError(
                f"unknown override {k!r} for this controller; known: "
                f"{', '.join(sorted(names | set(extra)))}"
            )
    return fields_, kwargs


def make_controller(
    name: str,
    nominal: RobotParams | None = None,
    sim: SimConfig | None = None,
    **overrides: Any,
) -> Controller:
    """One of :data:`CONTROLLER_NAMES`, with the project's gains, overridable by keyword.

    :raises ValueError: unknown name or unknown override.
    """
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLER_NAMES)}")
    if name in ("anfitsm", "hsia"):
        f, kw = _split(TDEControlParams, overrides, ("signs",))
        p = dataclasses.replace(TDEControlParams(), **f)
        if name == "hsia":
            p = hsia_params(p)
        return TDEController(nominal, sim, p, **kw)
    if name == "jin":
        ov = dict(overrides)
        rho = ov.pop("rho", JinParams().rho)
        JinParams(rho=rho)  # validates rho
        fixed = {"gamma", "rho0"} & set(ov)
        if fixed:
            raise ValueError(f"Jin's TDC has a constant rho (gamma = 0, rho0 = rho): cannot "
                             f"override {sorted(fixed)}")
        f, kw = _split(TDEControlParams, ov, ("signs",))
        base = dataclasses.replace(TDEControlParams(), **f)
        return TDEController(nominal, sim, jin_params(rho, base), **kw)
    if name == "smc":
        f, kw = _split(SMCParams, overrides, ("initial_pose",))
        return SMC(nominal, sim, dataclasses.replace(SMCParams(), **f), **kw)
    f, kw = _split(CTCParams, overrides, ("initial_pose",))
    return CTC(nominal, sim, dataclasses.replace(CTCParams(), **f), **kw)


__all__ = [
    "CONTROLLER_NAMES",
    "CTC",
    "LABELS",
    "SMC",
    "Controller",
    "NominalModel",
    "TDEController",
    "make_controller",
]
