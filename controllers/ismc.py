"""Integral sliding-mode control with a boundary layer on the nominal model (baseline beyond
the paper).  With e = Θ - Θ_d (measured) and ∫e with conditional integration
(:mod:`controllers.integral`):

    s = ė + 2λ e + λ² ∫e,
    τ = M̂(Θ) (Θ̈_d - 2λ ė - λ² e) + Ĉ(Θ, Θ̇) Θ̇ + Ĝ(Θ) - k sat(s / Φ_b),

the first three terms the equivalent control of ṡ = 0 on the nominal model; on s = 0 the
error obeys (p + λ)² e = 0 after differentiation, and a constant disturbance d leaves
s = 0 with ∫e absorbing it (e → 0), where SMC's s = ė + λ e settles at e ≠ 0 inside the
boundary layer (tests/controllers/test_integral.py).
"""

from __future__ import annotations

import numpy as np

from controllers import kernels as CK
from controllers.integral import IntegralModelController
from controllers.params import ISMCParams
from controllers.registry import ControllerSpec, params_builder, register, stored_fields
from schonflies_env.robot.params import RobotParams, SimConfig


class ISMC(IntegralModelController):
    """Integral SMC; the law is :func:`controllers.kernels.ismc_row`."""

    law_kind = CK.KIND_ISMC

    def __init__(self, nominal: RobotParams | None = None, sim: SimConfig | None = None,
                 params: ISMCParams | None = None,
                 initial_pose: np.ndarray | None = None) -> None:
        super().__init__(nominal, sim, initial_pose)
        self.params = params or ISMCParams()
        p = self.params
        self._pack_integral({CK.G_LAM: p.lam, CK.G_K: p.k, CK.G_BOUNDARY: p.boundary})

    def __repr__(self) -> str:
        return f"ISMC({self.params})"


register(ControllerSpec(
    name="ismc", label="Integral SMC", build=params_builder(ISMC, ISMCParams), color="tab:cyan",
    tuning={"lam": [2.0, 100.0], "k": [0.5, 30.0], "boundary": [0.01, 10.0]},
    stored=stored_fields(ISMCParams, ("lam", "k", "boundary")), line_style=(0, (4, 2))))

__all__ = ["ISMC"]
