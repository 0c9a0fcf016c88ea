"""Joint PID with gravity feed-forward: the controller an industrial drive would run
(baseline beyond the paper):

    τ = Ĝ(Θ) - K_p e - K_d ė - K_i ∫e,

e = Θ - Θ_d (measured), Ĝ of the nominal model (Eq. 16), ∫e by conditional integration
(:mod:`controllers.integral`).  No inertia, Coriolis or acceleration feed-forward.
"""

from __future__ import annotations

import numpy as np

from controllers import kernels as CK
from controllers.integral import IntegralModelController
from controllers.params import PIDParams
from controllers.registry import ControllerSpec, params_builder, register, stored_fields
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


register(ControllerSpec(
    name="pid", label="PID + gravity", build=params_builder(PID, PIDParams), color="tab:brown",
    tuning={"kp": [1.0, 1e4], "kd": [0.01, 100.0], "ki": [1.0, 1e6]},
    stored=stored_fields(PIDParams, ("kp", "kd", "ki"))))

__all__ = ["PID"]
