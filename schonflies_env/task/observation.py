"""Layout of the observation every policy sees (environment and analytic controllers alike).

Only what a real controller measures or knows: measured joints and rates (with the
scenario's noise), the reference, the time, and its own previous saturated command.
Never the plant's true parameters or the fault.
"""

from __future__ import annotations

import numpy as np

# Start columns (integers, for the compiled kernels) and the slices derived from them.
THETA0 = 0  # measured Θ [rad]; the plant writes [Θ, Θ̇] (8 columns) here
THETA_DOT0 = 4  # measured Θ̇ [rad/s]
REF0 = 8  # reference [Θ_d, Θ̇_d, Θ̈_d] (12 columns, the episode's reference table order)
TIME = 20  # t [s]
TAU_PREV0 = 21  # previous saturated command τ_{t-L} [N m]
OBS_DIM = 25

THETA = slice(THETA0, THETA0 + 4)
THETA_DOT = slice(THETA_DOT0, THETA_DOT0 + 4)
THETA_D = slice(REF0, REF0 + 4)  # reference Θ_d [rad]
THETA_DOT_D = slice(REF0 + 4, REF0 + 8)  # reference Θ̇_d [rad/s]
THETA_DDOT_D = slice(REF0 + 8, REF0 + 12)  # reference Θ̈_d [rad/s^2]
REFERENCE = slice(REF0, REF0 + 12)
TAU_PREV = slice(TAU_PREV0, TAU_PREV0 + 4)


def as_obs_batch(obs: np.ndarray) -> np.ndarray:
    """(N, OBS_DIM) view of an observation or a batch of them."""
    o = np.asarray(obs, dtype=np.float64)
    if o.shape[-1] != OBS_DIM or o.ndim > 2:
        raise ValueError(
            f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), got {o.shape}"
        )
    return o.reshape(-1, OBS_DIM)
