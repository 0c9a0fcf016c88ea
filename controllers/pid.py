"""Joint PID with gravity feed-forward: the controller an industrial drive would run
(baseline beyond the paper):

    τ = Ĝ(Θ) - K_p e - K_d ė - K_i ∫e,

e = Θ - Θ_d (measured), Ĝ of the nominal model (Eq. 16), ∫e by conditional integration
(:mod:`controllers.integral`).  No inertia, Coriolis or acceleration feed-forward.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from controllers import kernels as CK
from controllers.integral import IntegralModelController
from controllers.params import PIDParams
from controllers.registry import ControllerSpec, register, split_overrides
from schonflies_env.robot.params import RobotParams, SimConfig


class PID(IntegralModelController):
    """Joint PID + gravity feed-forward; the law is :func:`controllers.kernels.pid_row`."""

    law_kind = CK.KIND_PID

    def __init__(self, nominal: RobotParams | None = None, sim: SimConfig | None = None,
                 params: PIDParams | None = None,
                 initial_pose: np.ndarray | None = None) -> None:
        super().__init__(nominal, sim, initial_pose)
        self.params = params or PIDParams()
        p = self.params
        self._pack_integral({CK.G_KP: p.kp, CK.G_KD: p.kd, CK.G_KI: p.ki})

    def __repr__(self) -> str:
        return f"PID({self.params})"


def build(nominal: RobotParams | None = None, sim: SimConfig | None = None,
          **overrides: Any) -> PID:
    """PID with the shipped gains; overrides: PIDParams fields, ``initial_pose``."""
    f, kw = split_overrides(PIDParams, overrides, ("initial_pose",))
    return PID(nominal, sim, dataclasses.replace(PIDParams(), **f), **kw)


def _stored() -> dict[str, float]:
    s = PIDParams()
    return {"kp": s.kp, "kd": s.kd, "ki": s.ki}


register(ControllerSpec(
    name="pid", label="PID + gravity", build=build, color="tab:brown",
    tuning={"kp": [1.0, 1e4], "kd": [0.01, 100.0], "ki": [1.0, 1e6]},
    stored=_stored))

__all__ = ["PID"]
