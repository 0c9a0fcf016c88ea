"""Shared construction of the baselines with integral action (beyond the paper): integral
SMC (:mod:`controllers.ismc`), PID-CTC (:mod:`controllers.pidctc`) and the joint PID with
gravity feed-forward (:mod:`controllers.pid`).

Each is a compiled law of :mod:`controllers.kernels` on the nominal model (Eq. 16) with
memory [pose estimate (4), ∫e (4)].  The integral ∫e = Σ L e_k (rectangle rule) is frozen
on actuator i while |τ_{t-L,i}| reached the torque limit (conditional integration, the
same anti-windup for all three; the TDE law's ρ uses the same rule, ``freeze``).
"""

from __future__ import annotations

import numpy as np

from controllers import kernels as CK
from controllers.base import ModelBasedController
from schonflies_env.robot.params import RobotParams, SimConfig

SAT_FRACTION = 1.0 - 1e-9
"""|τ_{t-L,i}| >= τ_max (1 - 1e-9): saturated (as the TDE law's freeze threshold)."""


class IntegralModelController(ModelBasedController):
    """A model-based law with an integral of the joint error in its memory (columns 4-7)."""

    state_dim = CK.INT_MODEL_STATE

    def __init__(self, nominal: RobotParams | None = None, sim: SimConfig | None = None,
                 initial_pose: np.ndarray | None = None) -> None:
        super().__init__(nominal, sim, initial_pose)

    def _pack_integral(self, gains: dict[int, float]) -> None:
        """Pack ``gains`` plus the saturation threshold; memory: pose, ∫e = 0."""
        init = np.zeros(self.state_dim)
        init[:4] = self.initial_pose
        self._pack({**gains, CK.G_ISAT: self.sim.tau_max * SAT_FRACTION}, init)


__all__ = ["SAT_FRACTION", "IntegralModelController"]
