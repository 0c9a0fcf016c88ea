"""Fault detection and isolation from the TDE residual (Section 6.2, Eqs. 40-43).

The residual of Eq. 42 on the *nominal* model, at the previous sample,

    R_{t-L} = (M̂ Θ̈ + Ĉ Θ̇ + Ĝ - τ)_{t-L},   Θ̈_{t-L} ≈ (Θ̇_t - Θ̇_{t-L}) / L,

with the measured Θ, Θ̇ and the previous saturated command τ_{t-L}.  The plant obeys
M Θ̈ + C Θ̇ + G + Φ + σ = τ (Eq. 26), so R = -(Φ + σ) (the paper prints +, docs/paper.md
slip 6): actuator i's residual carries its own fault Φ_i directly, plus the model error
σ_i, and that is what isolates the fault.  The backward difference amplifies rate noise
by ~λ(M)/L (≈ 2500 at L = 0.2 ms), so the residual is low-pass filtered (first order,
time constant ``filter_time``, discretised exactly: r_f += (1 - exp(-L/T)) (R - r_f)).

Thresholds (Eq. 43, "Z_threshold ≥ σ̄"): calibrated from fault-free runs of the same
scenario (same uncertainty, same noise, same controller), per actuator,
Z_i = max(margin · max_{t ≥ warmup} |r_f,i(t)|, floor); an alarm on actuator i is
|r_f,i| > Z_i at t ≥ warmup.  Eq. 43's "t < L" reads t < T_f.

FDI metrics (the usual ones of the FDI literature): detection delay per faulty actuator,
false-alarm rate (fraction of fault-free samples with an alarm), missed detections, and
isolation accuracy (fraction of actuators whose post-onset alarm state matches the truth).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers import kernels as CK
from controllers.params import FDIParams
from schonflies_env.robot.compile_notice import notice, refresh
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.task import observation as O

# Memory columns: previous measured Θ, Θ̇ (0:8), pose estimate, filtered residual, started flag.
_POSE = slice(8, 12)


class TDEResidual:
    """Online residual generator of Eq. 42 with a first-order low-pass filter.

    Same memory convention as the controllers: one row per episode, ``update`` returns
    the raw and the filtered residual of the previous sample and updates the memory.
    """

    state_dim = CK.FDI_STATE
    _warm = False  # the compile notice has been given (once per process)

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        params: FDIParams | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        self.nominal = nominal or RobotParams()
        self.sim = sim or SimConfig()
        self.params = params or FDIParams()
        self.initial_pose = np.array(HOME_POSE if initial_pose is None else initial_pose,
                                     dtype=np.float64)
        T = self.params.filter_time
        self.alpha = 1.0 if T == 0.0 else 1.0 - math.exp(-self.sim.sample_time / T)
        self.nominal_array = self.nominal.as_array()  # the kernels' flat parameters
        self._ws = CK.new_scratch()
        g = np.zeros(CK.N_GAINS)
        g[CK.G_L] = self.sim.sample_time
        g[CK.G_TAU_MAX] = self.sim.tau_max
        g[CK.G_ALPHA] = self.alpha
        self.gains = g
        self.initial_row = np.zeros(self.state_dim)
        self.initial_row[_POSE] = self.initial_pose

    def initial_state(self, n: int) -> np.ndarray:
        return np.tile(self.initial_row, (n, 1))

    def update(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(raw R_{t-L}, filtered r_f) for the batch ``obs`` (N, OBS_DIM); updates ``state``.

        At the first sample of an episode there is no previous one: R = 0 there.  The
        computation is :func:`controllers.kernels.residual_row` (Eq. 42).
        """
        if not TDEResidual._warm:
            TDEResidual._warm = True
            refresh(CK.residual_rows, CK.SOURCES)
            notice("FDI residual", [CK.residual_rows], 3.0)
        o = np.ascontiguousarray(obs, dtype=np.float64)
        n = o.shape[0]
        if state.shape != (n, self.state_dim):
            raise ValueError(f"state must have shape ({n}, {self.state_dim}), got {state.shape}")
        direct = state.dtype == np.float64 and state.flags.c_contiguous
        mem = state if direct else np.ascontiguousarray(state, dtype=np.float64)
        raw = np.empty((n, 4))
        filt = np.empty((n, 4))
        CK.residual_rows(o, mem, self.gains, self.nominal_array, self._ws, raw, filt)
        if not direct:
            state[...] = mem
        return raw, filt

    def run(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Replay a logged observation sequence (K+1, N, OBS_DIM) causally.

        :returns: (raw, filtered), each (K+1, N, 4); sample k holds the residual of
            sample k-1 computed at t_k (sample 0 is 0).  NaN observations (a lost
            episode) give NaN residuals from there on.
        """
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 3 or obs.shape[2] != O.OBS_DIM:
            raise ValueError(f"obs must be (K+1, N, {O.OBS_DIM}), got {obs.shape}")
        k1, n, _ = obs.shape
        raw = np.full((k1, n, 4), np.nan)
        filt = np.full((k1, n, 4), np.nan)
        state = self.initial_state(n)
        for k in range(k1):
            ok = np.isfinite(obs[k]).all(axis=1)
            if not ok.any():
                continue
            idx = np.flatnonzero(ok)
            sub = state[idx]
            r, f = self.update(obs[k, idx], sub)
            state[idx] = sub
            raw[k, idx] = r
            filt[k, idx] = f
        return raw, filt


def calibrate_thresholds(
    t: np.ndarray, residuals: Sequence[np.ndarray] | np.ndarray, params: FDIParams | None = None
) -> np.ndarray:
    """Thresholds Z (4,) from filtered residuals of fault-free runs (Eq. 43).

    :param t: (K+1,) sample times.
    :param residuals: filtered residuals, each (K+1, 4) or stacked (K+1, R, 4) over runs.
    :returns: Z_i = max(margin · max_{t >= warmup, runs} |r_f,i|, floor).
    """
    p = params or FDIParams()
    t = np.asarray(t, dtype=np.float64)
    r = np.asarray(residuals, dtype=np.float64)
    if r.ndim == 3 and r.shape[0] != t.size:  # a sequence of (K+1, 4) runs
        r = np.moveaxis(r, 0, 1)
    if r.ndim == 2:
        r = r[:, None, :]
    if r.shape[0] != t.size or r.shape[-1] != 4:
        raise ValueError(f"residuals must be (K+1, [R,] 4) with K+1 = {t.size}, got {r.shape}")
    sel = r[t >= p.warmup]
    peak = np.nanmax(np.abs(sel).reshape(-1, 4), axis=0)
    thr = np.maximum(p.margin * peak, p.floor)
    if not np.all(np.isfinite(thr)):
        raise ValueError("cannot calibrate FDI thresholds: no fault-free sample left after the "
                         f"warm-up on some actuator (thresholds {thr}); were all runs lost?")
    return thr


def alarms(t: np.ndarray, residual: np.ndarray, thresholds: np.ndarray,
           params: FDIParams | None = None) -> np.ndarray:
    """Boolean alarms |r_f,i| > Z_i for t >= warmup; shape of ``residual`` (K+1, ..., 4)."""
    p = params or FDIParams()
    t = np.asarray(t, dtype=np.float64)
    r = np.asarray(residual, dtype=np.float64)
    on = np.abs(np.nan_to_num(r)) > np.asarray(thresholds)
    on[t < p.warmup] = False
    return on


def fdi_metrics(t: np.ndarray, alarm: np.ndarray, faulty: Sequence[bool],
                onset: float | None, params: FDIParams | None = None) -> dict:
    """Detection delay, false alarms, missed detections and isolation of one run.

    :param alarm: (K+1, 4) alarms of one run (see :func:`alarms`).
    :param faulty: which actuators really have a fault (ground truth, 4 booleans).
    :param onset: fault onset T_f [s], or None for a fault-free run.
    :returns: dict with ``detection_delay`` (4 floats, NaN for healthy or missed
        actuators), ``first_detection_delay`` (earliest alarm on any actuator after the
        onset minus T_f), ``false_alarm_rate`` (fraction of samples with t in
        [warmup, T_f) and any alarm), ``false_alarm_time`` (first such t or NaN),
        ``missed`` (faulty actuators never alarmed after T_f), ``isolated`` (actuators
        alarmed after T_f), ``isolation_accuracy`` (fraction of the 4 actuators whose
        post-onset alarm state equals ``faulty``; NaN for a fault-free run).
    """
    p = params or FDIParams()
    t = np.asarray(t, dtype=np.float64)
    a = np.asarray(alarm, dtype=bool)
    f = np.asarray(faulty, dtype=bool)
    if a.shape != (t.size, 4) or f.shape != (4,):
        raise ValueError(f"alarm must be ({t.size}, 4) and faulty 4 booleans")
    t_f = math.inf if onset is None else float(onset)
    pre = (t >= p.warmup) & (t < t_f)
    pre_any = a[pre].any(axis=1)
    fa_rate = float(pre_any.mean()) if pre.any() else 0.0
    fa_time = float(t[pre][pre_any][0]) if pre_any.any() else math.nan
    out = {
        "false_alarm_rate": fa_rate,
        "false_alarm_time": fa_time,
        "detection_delay": [math.nan] * 4,
        "first_detection_delay": math.nan,
        "missed": [],
        "isolated": [],
        "isolation_accuracy": math.nan,
    }
    if onset is None:
        return out
    post = t >= t_f
    alarmed = a[post].any(axis=0)
    tp = t[post]
    for i in range(4):
        if alarmed[i]:
            d = float(tp[np.argmax(a[post, i])] - t_f)
            if f[i]:
                out["detection_delay"][i] = d
    any_post = a[post].any(axis=1)
    if any_post.any():
        out["first_detection_delay"] = float(tp[np.argmax(any_post)] - t_f)
    out["missed"] = [int(i) for i in np.flatnonzero(f & ~alarmed)]
    out["isolated"] = [int(i) for i in np.flatnonzero(alarmed)]
    out["isolation_accuracy"] = float(np.mean(alarmed == f))
    return out


__all__ = ["TDEResidual", "alarms", "calibrate_thresholds", "fdi_metrics"]
