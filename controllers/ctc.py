"""Computed-torque control (feedback linearisation) on the nominal model (Section 7 baseline).

    τ = M̂(Θ) [Θ̈_d - K_d ė - K_p e] + Ĉ(Θ, Θ̇) Θ̇ + Ĝ(Θ),   K_p = ω_n², K_d = 2 ζ ω_n,

with e = Θ - Θ_d (measured) and M̂, Ĉ Θ̇, Ĝ of Eq. 16 evaluated with the *nominal*
parameters by the plant's own compiled code (:class:`controllers.base.NominalModel`).
Forward kinematics is warm-started from the previous pose estimate, kept in the memory.
It has no estimate of the fault or of the model error: that is the baseline's point.
"""

from __future__ import annotations

import numpy as np

from controllers.base import Controller, NominalModel
from controllers.params import CTCParams
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.task import observation as O

_POSE = slice(0, 4)


class ModelBasedController(Controller):
    """Shared memory handling of the controllers that evaluate the nominal model.

    Memory: the pose estimate 𝒳̂ (warm start of forward kinematics).  A row whose model
    evaluation fails (pose unreachable/singular for the nominal model) holds its previous
    command τ_{t-L}.
    """

    state_dim = 4

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        super().__init__(nominal, sim)
        pose = HOME_POSE if initial_pose is None else np.asarray(initial_pose, dtype=np.float64)
        if pose.shape != (4,) or not np.isfinite(pose).all():
            raise ValueError(f"initial_pose must be 4 finite numbers, got {initial_pose!r}")
        self.initial_pose = pose.copy()
        self.model = NominalModel(self.nominal)

    def initial_state(self, n: int) -> np.ndarray:
        return np.tile(self.initial_pose, (n, 1))

    def _model(self, obs: np.ndarray, state: np.ndarray):
        pose = np.ascontiguousarray(state[:, _POSE])
        M, cqd, G, ok = self.model.evaluate(obs[:, O.THETA], obs[:, O.THETA_DOT], pose)
        state[:, _POSE] = pose
        return M, cqd, G, ok

    @staticmethod
    def _hold_failed(tau: np.ndarray, obs: np.ndarray, ok: np.ndarray) -> np.ndarray:
        if not ok.all():
            tau[~ok] = obs[~ok, O.TAU_PREV]
        return tau


class CTC(ModelBasedController):
    """Computed-torque control with gains from :class:`~schonflies_env.robot.params.CTCParams`."""

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        params: CTCParams | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        super().__init__(nominal, sim, initial_pose)
        self.params = params or CTCParams()

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        p = self.params
        e = obs[:, O.THETA] - obs[:, O.THETA_D]
        ed = obs[:, O.THETA_DOT] - obs[:, O.THETA_DOT_D]
        v = obs[:, O.THETA_DDOT_D] - 2.0 * p.zeta * p.omega_n * ed - p.omega_n**2 * e
        M, cqd, G, ok = self._model(obs, state)
        tau = np.einsum("nij,nj->ni", M, v) + cqd + G
        return self._hold_failed(tau, obs, ok)

    def __repr__(self) -> str:
        return f"CTC({self.params})"


__all__ = ["CTC", "ModelBasedController"]
