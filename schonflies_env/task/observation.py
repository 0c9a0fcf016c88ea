"""Layout of the observation every policy sees (environment and analytic controllers alike).

Only what a real controller measures or knows: measured joints and rates (with the
scenario's noise), the reference, the time, and its own previous saturated command.
Never the plant's true parameters or the fault.
"""

from __future__ import annotations

import numpy as np

THETA = slice(0, 4)  # measured Θ [rad]
THETA_DOT = slice(4, 8)  # measured Θ̇ [rad/s]
THETA_D = slice(8, 12)  # reference Θ_d [rad]
THETA_DOT_D = slice(12, 16)  # reference Θ̇_d [rad/s]
THETA_DDOT_D = slice(16, 20)  # reference Θ̈_d [rad/s^2]
TIME = 20  # t [s]
TAU_PREV = slice(21, 25)  # previous saturated command τ_{t-L} [N m]
OBS_DIM = 25

NAMES = (
    [f"theta_{i}" for i in range(1, 5)]
    + [f"theta_dot_{i}" for i in range(1, 5)]
    + [f"theta_d_{i}" for i in range(1, 5)]
    + [f"theta_dot_d_{i}" for i in range(1, 5)]
    + [f"theta_ddot_d_{i}" for i in range(1, 5)]
    + ["time"]
    + [f"tau_prev_{i}" for i in range(1, 5)]
)


def as_obs_batch(obs: np.ndarray) -> np.ndarray:
    """(N, OBS_DIM) view of an observation or a batch of them."""
    o = np.asarray(obs, dtype=np.float64)
    if o.shape[-1] != OBS_DIM or o.ndim > 2:
        raise ValueError(
            f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), got {o.shape}"
        )
    return o.reshape(-1, OBS_DIM)
