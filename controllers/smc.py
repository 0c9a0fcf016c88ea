"""Conventional sliding-mode control with a boundary layer on the nominal model (baseline).

A feedback-linearising sliding-mode law (the nominal model supplies only the vector
Ĉ(Θ, Θ̇) Θ̇, not the matrix Ĉ that Slotine and Li's Ĉ Θ̇_r form needs), with e = Θ - Θ_d
(measured):

    s = ė + λ e,
    τ = M̂(Θ) (Θ̈_d - λ ė) + Ĉ(Θ, Θ̇) Θ̇ + Ĝ(Θ) - k sat(s / Φ_b),

sat(x) = clip(x, -1, 1): a linear gain k/Φ_b inside the boundary layer |s| < Φ_b
replaces the discontinuous k sgn(s) (the chattering the paper's ANFITSM claims to avoid).
M̂, Ĉ Θ̇, Ĝ come from the plant's own dynamics code with the nominal parameters.
"""

from __future__ import annotations

import numpy as np

from controllers import kernels as CK
from controllers.base import ModelBasedController
from controllers.params import SMCParams
from controllers.registry import ControllerSpec, params_builder, register, stored_fields
from schonflies_env.robot.params import RobotParams, SimConfig


class SMC(ModelBasedController):
    """Boundary-layer SMC with gains from :class:`~controllers.params.SMCParams`.

    The law is :func:`controllers.kernels.smc_row` (one implementation, compiled).
    """

    law_kind = CK.KIND_SMC

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        params: SMCParams | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        super().__init__(nominal, sim, initial_pose)
        self.params = params or SMCParams()
        p = self.params
        self._pack({CK.G_LAM: p.lam, CK.G_K: p.k, CK.G_BOUNDARY: p.boundary}, self.initial_pose)

    def __repr__(self) -> str:
        return f"SMC({self.params})"


__all__ = ["SMC"]


register(ControllerSpec(
    name="smc", label="SMC", build=params_builder(SMC, SMCParams), color="tab:blue",
    tuning={"lam": (2.0, 100.0), "k": (0.5, 30.0), "boundary": (0.01, 10.0)},
    stored=stored_fields(SMCParams, ("lam", "k", "boundary"))))

