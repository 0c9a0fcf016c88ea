"""Computed-torque control with integral action (PID-CTC) on the nominal model (baseline
beyond the paper):

    τ = M̂(Θ) [Θ̈_d - K_d ė - K_p e - K_i ∫e] + Ĉ(Θ, Θ̇) Θ̇ + Ĝ(Θ),

with ∫e by conditional integration (:mod:`controllers.integral`) and the nominal error
dynamics' characteristic polynomial (p² + 2ζω_n p + ω_n²)(p + ω_i):
K_d = 2ζω_n + ω_i, K_p = ω_n² + 2ζω_n ω_i, K_i = ω_n² ω_i (ω_i = 0: CTC).
"""

from __future__ import annotations

import numpy as np

from controllers import kernels as CK
from controllers.integral import IntegralModelController
from controllers.params import PIDCTCParams
from controllers.registry import ControllerSpec, params_builder, register, stored_fields
from schonflies_env.robot.params import RobotParams, SimConfig


def pidctc_gains(p: PIDCTCParams) -> tuple[float, float, float]:
    """(K_p, K_d, K_i) of the poles (p² + 2ζω_n p + ω_n²)(p + ω_i)."""
    wn, wi, z = p.omega_n, p.omega_i, p.zeta
    return wn**2 + 2.0 * z * wn * wi, 2.0 * z * wn + wi, wn**2 * wi


class PIDCTC(IntegralModelController):
    """PID-CTC; the law is :func:`controllers.kernels.pidctc_row`."""

    law_kind = CK.KIND_PIDCTC

    def __init__(self, nominal: RobotParams | None = None, sim: SimConfig | None = None,
                 params: PIDCTCParams | None = None,
                 initial_pose: np.ndarray | None = None) -> None:
        super().__init__(nominal, sim, initial_pose)
        self.params = params or PIDCTCParams()
        kp, kd, ki = pidctc_gains(self.params)
        self._pack_integral({CK.G_KP: kp, CK.G_KD: kd, CK.G_KI: ki})

    def __repr__(self) -> str:
        return f"PIDCTC({self.params})"


register(ControllerSpec(
    name="pidctc", label="PID-CTC", build=params_builder(PIDCTC, PIDCTCParams), color="tab:olive",
    # ζ is not free yet (its whole-vector re-tune was stopped unconverged, docs/controllers.md):
    # ζ = 1 until a tuning of (ω_n, ω_i, ζ) with the box ζ ∈ [0.3, 3] of CTC is stored
    tuning={"omega_n": [2.0, 200.0], "omega_i": [0.1, 200.0]},
    stored=stored_fields(PIDCTCParams, ("omega_n", "omega_i")),
    line_style=(0, (4, 2))))

__all__ = ["PIDCTC", "pidctc_gains"]
