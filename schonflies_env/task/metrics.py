"""Tracking criteria of Eq. 45 and effort/chattering measures, on the control sample grid.

Eq. 45 (with |e|² read as the squared Euclidean norm):

    ITAE = ∫ t |e(t)|₁ dt,   ITASE = ∫ t |e(t)|₂² dt,   IASE = ∫ |e(t)|₂² dt.

The integrals are right-endpoint sums over the samples t_k = k L, k = 1..K, exactly as
:class:`schonflies_env.task.episode.EpisodeBatch` accumulates them (ITAE += t_k |e_k|₁ L, ...),
so the numbers here agree with the environment's.  Per coordinate, the criterion of
coordinate i uses |e_i| (ITAE) or e_i² (ITASE, IASE); the joint-space totals are the sums
over the four joints (= the environment's).  In task space, x, y, z are in metres and ψ in
radians: the total is given for the position (x, y, z) and ψ is reported on its own.

Samples that are NaN (a lost episode, after the loss) are skipped, which is again what
the environment does (it stops accumulating when an episode is terminated).

Effort and chattering (for the paper's claim of "bounded, fluctuation-free" commands,
Fig. 10), on the saturated command τ_k applied over [t_{k-1}, t_k]:

* RMS torque  sqrt(mean_k τ_k²)  per actuator [N m];
* total variation  TV = Σ_k |τ_k - τ_{k-1}|  per actuator [N m]; TV / duration [N m/s];
* time at the torque limit  L · #{k : |τ_k| >= τ_max}  per actuator [s];
* peak |τ| per actuator [N m].
"""

from __future__ import annotations

import numpy as np

CRITERIA = ("ITAE", "ITASE", "IASE")
JOINTS = ("theta1", "theta2", "theta3", "theta4")
TASK = ("x", "y", "z", "psi")


def _check(t: np.ndarray, x: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D sample grid with >= 2 samples, got shape {t.shape}")
    if x.shape[0] != t.size:
        raise ValueError(f"{name} must have {t.size} samples along axis 0, got {x.shape}")
    return t, x


def sample_time(t: np.ndarray) -> float:
    """L of a uniform grid t_k = k L (checked)."""
    t = np.asarray(t, dtype=np.float64)
    L = float(t[1] - t[0])
    if not (L > 0.0) or not np.allclose(np.diff(t), L, rtol=1e-9, atol=1e-12):
        raise ValueError("t must be a uniform, increasing grid")
    return L


def error_criteria(t: np.ndarray, e: np.ndarray) -> dict[str, np.ndarray]:
    """ITAE, ITASE, IASE (Eq. 45) per coordinate, right-endpoint sums over k = 1..K.

    :param t: (K+1,) sample times t_k = k L.
    :param e: (K+1, ..., n) errors at t_k; leading axis time, last axis the coordinates
        (any batch axes in between).  Sample 0 is not used (right-endpoint rule).
    :returns: {"ITAE", "ITASE", "IASE"} -> arrays of shape e.shape[1:].
    """
    t, e = _check(t, e, "e")
    L = sample_time(t)
    tk = t[1:].reshape((-1,) + (1,) * (e.ndim - 1))
    ek = e[1:]
    return {
        "ITAE": np.nansum(tk * np.abs(ek), axis=0) * L,
        "ITASE": np.nansum(tk * ek**2, axis=0) * L,
        "IASE": np.nansum(ek**2, axis=0) * L,
    }


def criteria_table(t: np.ndarray, e_joint: np.ndarray, e_task: np.ndarray | None = None) -> dict:
    """Eq. 45 in joint space (per joint and total) and, if given, task space.

    :param e_joint: (K+1, 4) joint error Θ - Θ_d (true, not measured).
    :param e_task: (K+1, 4) task error 𝒳 - 𝒳_d.
    :returns: nested dict of floats: {"joint": {crit: {"theta1".., "total"}},
        "task": {crit: {"x", "y", "z", "psi", "position"}}}.
    """
    out: dict = {"joint": {}}
    cj = error_criteria(t, e_joint)
    for c in CRITERIA:
        v = cj[c]
        out["joint"][c] = {**{j: float(v[i]) for i, j in enumerate(JOINTS)},
                           "total": float(np.sum(v))}
    if e_task is not None:
        ct = error_criteria(t, e_task)
        out["task"] = {}
        for c in CRITERIA:
            v = ct[c]
            out["task"][c] = {**{j: float(v[i]) for i, j in enumerate(TASK)},
                              "position": float(np.sum(v[:3]))}
    return out


def effort_measures(t: np.ndarray, tau: np.ndarray, tau_max: float) -> dict[str, np.ndarray]:
    """RMS torque, total variation, TV rate, time at the limit and peak, per actuator.

    :param t: (K+1,) sample times.
    :param tau: (K+1, ..., 4) saturated command; sample k is the command applied over
        [t_{k-1}, t_k] (sample 0 is not used).  NaN samples (after a loss) are skipped.
    :param tau_max: the actuator limit [N m].
    """
    t, tau = _check(t, tau, "tau")
    if not (np.isfinite(tau_max) and tau_max > 0.0):
        raise ValueError(f"tau_max must be > 0, got {tau_max}")
    L = sample_time(t)
    u = tau[1:]
    valid = np.isfinite(u)
    n = np.maximum(valid.sum(axis=0), 1)
    du = np.abs(np.diff(u, axis=0))
    tv = np.nansum(du, axis=0)
    duration = n * L
    return {
        "rms": np.sqrt(np.nansum(u**2, axis=0) / n),
        "tv": tv,
        "tv_rate": tv / duration,
        "time_at_limit": np.sum(np.abs(np.nan_to_num(u)) >= tau_max * (1.0 - 1e-12), axis=0) * L,
        "peak": np.nanmax(np.abs(u), axis=0),
    }


__all__ = ["CRITERIA", "JOINTS", "TASK", "criteria_table", "effort_measures", "error_criteria",
           "sample_time"]
