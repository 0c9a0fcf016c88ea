"""The state at a loss: what a protective stop has to absorb when a controller gives up."""

from __future__ import annotations

import numpy as np

from schonflies_env.robot.dynamics import joint_model_rows
from schonflies_env.robot.params import HOME_POSE, RobotParams


def state_at_loss(true_log: np.ndarray, nominal: RobotParams | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(kinetic energy [J], peak joint speed [rad/s]) at the last sample before each loss.

    The kinetic energy ½ Θ̇ᵀ M(Θ) Θ̇ with the nominal joint-space inertia (Eq. 10 mapped to
    the joints) is what a protective stop has to dissipate when the controller gives up:
    the energy a brake absorbs and the energy of an impact, the quantities the
    collaborative-robot safety limits are written in.  The peak joint speed is reported with
    it (the motor-side view).  NaN where a run has no finite sample (lost at once).

    :param true_log: the runner's ``true`` log of the lost runs, (K+1, N, 8): Θ, Θ̇ per
        sample, NaN after the loss.
    :param nominal: the model whose inertia weighs the speeds (default: the nominal robot).
    """
    p = nominal or RobotParams()
    n = true_log.shape[1]
    ke, speed = np.full(n, np.nan), np.full(n, np.nan)
    ok = np.isfinite(true_log).all(axis=2)
    rows = [j for j in range(n) if ok[:, j].any()]
    if not rows:
        return ke, speed
    last = np.array([true_log[np.flatnonzero(ok[:, j])[-1], j] for j in rows])
    th = np.ascontiguousarray(last[:, :4])
    thd = np.ascontiguousarray(last[:, 4:])
    guess = np.ascontiguousarray(np.tile(np.asarray(HOME_POSE, dtype=np.float64), (len(rows), 1)))
    m = joint_model_rows(p.as_array(), th, thd, guess, True)
    e = 0.5 * np.einsum("ni,nij,nj->n", thd, m["M"], thd)
    ke[rows] = np.where(m["status"] == 0, e, np.nan)
    speed[rows] = np.max(np.abs(thd), axis=1)
    return ke, speed


__all__ = ["state_at_loss"]
