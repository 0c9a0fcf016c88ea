"""Computed-torque control (feedback linearisation) on the nominal model (Section 7 baseline).

    τ = M̂(Θ) [Θ̈_d - K_d ė - K_p e] + Ĉ(Θ, Θ̇) Θ̇ + Ĝ(Θ),   K_p = ω_n², K_d = 2 ζ ω_n,

with e = Θ - Θ_d (measured) and M̂, Ĉ Θ̇, Ĝ of Eq. 16 evaluated with the *nominal*
parameters by the plant's own compiled code (:func:`schonflies_env.robot.kernels.joint_model`).
Forward kinematics is warm-started from the previous pose estimate, kept in the memory.
It has no estimate of the fault or of the model error: that is the baseline's point.
"""

from __future__ import annotations

import numpy as np

from controllers import kernels as CK
from controllers.base import ModelBasedController
from controllers.params import CTCParams
from controllers.registry import ControllerSpec, params_builder, register, stored_fields
from schonflies_env.robot.params import RobotParams, SimConfig


class CTC(ModelBasedController):
    """Computed-torque control with gains from :class:`~controllers.params.CTCParams`.

    The law is :func:`controllers.kernels.ctc_row` (one implementation, compiled).
    """

    law_kind = CK.KIND_CTC

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        params: CTCParams | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        super().__init__(nominal, sim, initial_pose)
        self.params = params or CTCParams()
        p = self.params
        # K_d = 2 ζ ω_n, K_p = ω_n²
        self._pack({CK.G_KD: 2.0 * p.zeta * p.omega_n, CK.G_KP: p.omega_n**2},
                   self.initial_pose)

    def __repr__(self) -> str:
        return f"CTC({self.params})"


__all__ = ["CTC", "ModelBasedController"]


register(ControllerSpec(
    name="ctc", label="CTC", build=params_builder(CTC, CTCParams), color="tab:green",
    # ζ: from 0.3 (37 % overshoot of the nominal error dynamics) to 3 (a slow real pole)
    tuning={"omega_n": (2.0, 300.0), "zeta": (0.3, 3.0)},
    stored=stored_fields(CTCParams, ("omega_n", "zeta"))))

