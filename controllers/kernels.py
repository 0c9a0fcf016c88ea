"""Compiled control laws: the one implementation of every analytic controller and of the
FDI residual, batched over rows (one environment is a batch of one).

Each law is a scalar-row function, inlined into its callers: the SB3 ``predict`` kernel
(:func:`predict_rows_accel`), the residual kernel (:func:`residual_rows`) and the suite runner's
closed loop (:mod:`baselines.engine.runner`), so the environment, a batch and a whole experiment
run the same arithmetic.  A law reads one observation row (layout of
:mod:`schonflies_env.task.observation`), updates its memory row in place and writes the
torque command [N m].  Its gains are packed in a float vector (``G_*`` columns, built by
the controller classes); the model-based laws evaluate the nominal model (Eq. 16) through
:func:`schonflies_env.robot.kernels.joint_model_ws` into caller-owned scratch (``ws`` of
:func:`new_scratch`, ``W`` of :func:`~schonflies_env.robot.kernels.new_model_scratch`), so
a law allocates nothing per row (the batch kernels allocate their scratch once per call).

Laws (``KIND_*``):

* ANFITSM-TDE (Hsia: γ = 0, ρ0 = 0; Jin: γ = 0, ρ0 > 0): sliding variable Eq. 29,
  time-delay estimate Eq. 34, control law Eq. 35 (fixed feedback signs, or as printed),
  adaptive gain Eq. 33 with the clip/freeze/leak anti-windup (:mod:`controllers.tdc`);
* boundary-layer SMC on the nominal model (:mod:`controllers.smc`);
* computed-torque control on the nominal model (:mod:`controllers.ctc`);
* baselines with integral action beyond the paper (:mod:`controllers.integral`): integral
  SMC, PID-CTC and the joint PID with gravity feed-forward, each with conditional
  integration (∫e_i frozen while actuator i saturated in the previous period);
* the TDE residual of Eq. 42 with its first-order filter (:mod:`controllers.fdi`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit, prange

from schonflies_env.robot import kernels as K
from schonflies_env.robot.array_table import (
    B1_1D,
    F8_1D,
    F8_2D,
    F8_3D,
    b1_1d,
    f8_1d,
    f8_2d,
    f8_3d,
    unowned,
)
from schonflies_env.robot.params import HOME_POSE
from schonflies_env.task import observation as _O

# The observation's columns (schonflies_env.task.observation), as the laws read them:
# measured Θ and Θ̇, the reference Θ_d, Θ̇_d, Θ̈_d and the previous saturated command.
TH0, THD0, TAU0 = _O.THETA0, _O.THETA_DOT0, _O.TAU_PREV0
QD0, QDD0, QDDD0 = _O.REF0, _O.REF0 + 4, _O.REF0 + 8

_kw = {"cache": True, "nogil": True, "error_model": "numpy"}
_kw_inline = {**_kw, "inline": "always"}

KIND_TDE, KIND_SMC, KIND_CTC, KIND_ISMC, KIND_PIDCTC, KIND_PID = 0, 1, 2, 3, 4, 5
"""Law codes of :func:`law_row`."""

# Gains of every law: sample time L and torque limit first.
G_L, G_TAU_MAX = 0, 1
# ANFITSM-TDE / Hsia / Jin (Eqs. 29, 33-35).
(G_MBAR, G_2MU, G_MU2, G_C1, G_A1, G_C2, G_PHI, G_VARTHETA, G_GAMMA, G_RHO_MAX, G_LEAK,
 G_FREEZE, G_FB, G_SAT, G_A1C1, G_C2PHI, G_A1M1, G_PHIM1) = range(2, 20)
# SMC: s = ė + λ e, τ = M̂ (Θ̈_d - λ ė) + Ĉ Θ̇ + Ĝ - k sat(s / Φ_b).
G_LAM, G_K, G_BOUNDARY = 2, 3, 4
# CTC: τ = M̂ (Θ̈_d - K_d ė - K_p e) + Ĉ Θ̇ + Ĝ.
G_KD, G_KP = 2, 3
# Integral laws: ISMC uses G_LAM, G_K, G_BOUNDARY; PID-CTC and PID use G_KD, G_KP and
# G_KI; all freeze ∫e_i while |τ_{t-L,i}| >= G_ISAT (conditional integration).
G_KI, G_ISAT = 4, 5
# FDI residual (Eq. 42): filter coefficient 1 - exp(-L/T).
G_ALPHA = 2
N_GAINS = 20

TDE_STATE = 13  # memory: previous Θ̇, ∫e, ρ, started flag
MODEL_STATE = 4  # memory: the pose estimate (FK warm start)
INT_MODEL_STATE = 8  # memory: the pose estimate, then ∫e (integral laws)
FDI_STATE = 17  # memory: previous Θ, Θ̇, pose estimate, filtered residual, started flag
MAX_STATE = 13  # widest controller memory (the suite runner's memory rows)

_HOME = np.ascontiguousarray(HOME_POSE, dtype=np.float64)
_ZERO4 = np.zeros(4)
"""The acceleration offset of the laws run without one (x + 0.0 == x: bit for bit)."""
NO_OFFSET = np.zeros((0, 4))
"""OFF of :func:`predict_rows_accel` and :func:`predict_rows_parallel` run without offsets."""


@njit(**_kw)
def new_scratch():
    """Scratch of the model-based laws: ws[0] = M̂, ws[1] = J, ws[2] = rows Ĉ Θ̇, Ĝ, J̇ Θ̇
    and the retry pose, ws[3, 0] = the vector M̂ multiplies (one per thread)."""
    return np.zeros((4, 4, 4))


@njit(**_kw_inline)
def _sgn(x):
    """np.sign: -1, 0, +1 (NaN stays NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x  # 0.0, -0.0 or NaN


@njit(**_kw_inline)
def _clip(x, lo, hi):
    """np.clip of a scalar (NaN stays NaN)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(**_kw_inline)
def sig(x, a):
    """Sign-preserving power sig(x)^a = |x|^a sign(x) of Eq. 29 (docs/paper.md, slip 3)."""
    return _sgn(x) * abs(x) ** a


@njit(**_kw)
def sig_array(X, a, OUT):
    """sig of every element of the flat array X into OUT."""
    for n in range(X.shape[0]):
        OUT[n] = sig(X[n], a)


@njit(**_kw_inline)
def tde_estimate(obs, mem, g, i):
    """Ĥ_i = τ_{t-L,i} - M̃ (Θ̇_t - Θ̇_{t-L})_i / L (Eq. 34); 0 acceleration without a
    previous sample."""
    acc = (obs[THD0 + i] - mem[i]) / g[G_L]
    acc *= mem[12]
    return obs[TAU0 + i] - g[G_MBAR] * acc


@njit(**_kw)
def tde_estimate_rows(OBS, MEM, g, H):
    """tde_estimate of every row and actuator into H (N, 4); the memory is not changed."""
    for n in range(OBS.shape[0]):
        for i in range(4):
            H[n, i] = tde_estimate(OBS[n], MEM[n], g, i)


@njit(**_kw_inline)
def tde_row(obs, mem, g, tau):
    """:func:`tde_row_accel` without an acceleration offset."""
    tde_row_accel(obs, mem, g, _ZERO4, tau)


@njit(**_kw_inline)
def tde_row_accel(obs, mem, g, off, tau):
    """ANFITSM-TDE (Eqs. 29, 33-35) on one row; Hsia's / Jin's TDC for γ = 0.

    With e = Θ - Θ_d, Ĥ = τ_{t-L} - M̃ (Θ̇_t - Θ̇_{t-L}) / L (Eq. 34, 0 acceleration at the
    first sample), S of Eq. 29 with sig(e)^a = |e|^a sign(e), ρ of Eq. 33 (clip to
    [0, ρ_max], freeze while saturated, leak) and τ = Ĥ + M̃ [v + off] of Eq. 35 with
    v = Θ̈_d ∓ (...): ``off`` (4,) [rad/s²] is the acceleration residual of the residual
    environment's ``injection="acceleration"`` (controllers/tdc.py derives what it does),
    zero for the law alone.
    """
    L = g[G_L]
    for i in range(4):
        thd = obs[THD0 + i]
        e = obs[TH0 + i] - obs[QD0 + i]
        ed = thd - obs[QDD0 + i]
        h_hat = tde_estimate(obs, mem, g, i)
        ie = mem[4 + i] + L * e
        mem[4 + i] = ie
        ae = abs(e)
        # two powers, not four: sig(e)^a = sign(e) |e| |e|^(a-1), 0 at e = 0 since a - 1 > 0
        # and φ - 1 > 0 (params.py checks); the numpy reference took |e|^a, an ulp away
        # (tests/controllers/test_controller_traces.py), at half the law's cost
        pa = ae ** g[G_A1M1]
        pp = ae ** g[G_PHIM1]
        sg = _sgn(e)
        s = (ed + g[G_2MU] * e + g[G_MU2] * ie + g[G_C1] * (sg * (ae * pa))
             + g[G_C2] * (sg * (ae * pp)))
        rho = mem[8 + i]
        if g[G_GAMMA] > 0.0:
            abs_s = abs(s)
            d_rho = g[G_GAMMA] * abs_s * _sgn(abs_s - rho * rho / g[G_VARTHETA]) \
                - g[G_LEAK] * rho
            if g[G_FREEZE] != 0.0 and abs(obs[TAU0 + i]) >= g[G_SAT] and d_rho > 0.0:
                d_rho = 0.0
            rho = _clip(rho + L * d_rho, 0.0, g[G_RHO_MAX])
            mem[8 + i] = rho
        fb = (g[G_2MU] * ed + g[G_MU2] * e + g[G_A1C1] * pa * ed
              + g[G_C2PHI] * pp * ed + rho * s)
        tau[i] = h_hat + g[G_MBAR] * ((obs[QDDD0 + i] + g[G_FB] * fb) + off[i])
        mem[i] = thd
    mem[12] = 1.0


@njit(**_kw_inline)
def _mv(M, v, i):
    """(M v)_i summed as (M_i0 v_0 + M_i2 v_2) + (M_i1 v_1 + M_i3 v_3): numpy's einsum order,
    so that the compiled laws reproduce the numpy reference bit for bit (a chattering
    closed loop amplifies a last-bit difference to a visible one over 17,500 periods)."""
    return (M[i, 0] * v[0] + M[i, 2] * v[2]) + (M[i, 1] * v[1] + M[i, 3] * v[3])


@njit(**_kw_inline)
def nominal_model(p, th, thd, pose, ws, W):
    """Nominal M̂, Ĉ Θ̇, Ĝ (Eq. 16) into ws at measured joints; FK warm-started from
    ``pose`` (updated in place), retried once from HOME_POSE.  True if it succeeded.  W is
    the robot kernels' scratch (:func:`schonflies_env.robot.kernels.new_model_scratch`)."""
    M, J = ws[0], ws[1]
    cqd, G, jdqd, xr = ws[2, 0], ws[2, 1], ws[2, 2], ws[2, 3]
    if K.joint_model_ws(p, th, thd, pose, M, cqd, G, J, jdqd, W) == K.OK:
        return True
    for j in range(4):
        xr[j] = _HOME[j]
    if K.joint_model_ws(p, th, thd, xr, M, cqd, G, J, jdqd, W) == K.OK:
        for j in range(4):
            pose[j] = xr[j]
        return True
    return False


@njit(**_kw_inline)
def model_or_hold(p, obs, mem, ws, W, tau):
    """:func:`nominal_model` at the row's measured joints (FK warm start: the pose in mem[0:4]);
    if it fails, the row holds its previous command τ_{t-L} and False is returned."""
    if nominal_model(p, obs[TH0:TH0 + 4], obs[THD0:THD0 + 4], mem[0:4], ws, W):
        return True
    for i in range(4):
        tau[i] = obs[TAU0 + i]
    return False


@njit(**_kw_inline)
def smc_row(obs, mem, g, p, ws, W, tau):
    """Boundary-layer SMC: τ = M̂ (Θ̈_d - λ ė) + Ĉ Θ̇ + Ĝ - k sat((ė + λ e) / Φ_b); a row
    whose model fails holds τ_{t-L}."""
    smc_row_accel(obs, mem, g, p, ws, W, _ZERO4, tau)


@njit(**_kw_inline)
def smc_row_accel(obs, mem, g, p, ws, W, off, tau):
    """:func:`smc_row` with the acceleration offset ``off`` added to its acceleration
    command: τ = M̂ (Θ̈_d - λ ė + off) + ..."""
    if not model_or_hold(p, obs, mem, ws, W, tau):
        return
    lam = g[G_LAM]
    M, v = ws[0], ws[3, 0]
    for j in range(4):
        v[j] = (obs[QDDD0 + j] - lam * (obs[THD0 + j] - obs[QDD0 + j])) + off[j]
    for i in range(4):
        s = _mv(M, v, i)
        e = obs[TH0 + i] - obs[QD0 + i]
        ed = obs[THD0 + i] - obs[QDD0 + i]
        sv = ed + lam * e
        tau[i] = s + ws[2, 0, i] + ws[2, 1, i] - g[G_K] * _clip(sv / g[G_BOUNDARY], -1.0, 1.0)


@njit(**_kw_inline)
def ctc_row(obs, mem, g, p, ws, W, tau):
    """Computed torque: τ = M̂ (Θ̈_d - K_d ė - K_p e) + Ĉ Θ̇ + Ĝ; a row whose model fails
    holds τ_{t-L}."""
    ctc_row_accel(obs, mem, g, p, ws, W, _ZERO4, tau)


@njit(**_kw_inline)
def ctc_row_accel(obs, mem, g, p, ws, W, off, tau):
    """:func:`ctc_row` with the acceleration offset ``off`` added to its acceleration
    command: τ = M̂ (Θ̈_d - K_d ė - K_p e + off) + Ĉ Θ̇ + Ĝ (a decoupled acceleration
    through the nominal inertia, not a torque through the plant's)."""
    if not model_or_hold(p, obs, mem, ws, W, tau):
        return
    M, v = ws[0], ws[3, 0]
    for j in range(4):
        e = obs[TH0 + j] - obs[QD0 + j]
        ed = obs[THD0 + j] - obs[QDD0 + j]
        v[j] = (obs[QDDD0 + j] - g[G_KD] * ed - g[G_KP] * e) + off[j]
    for i in range(4):
        tau[i] = _mv(M, v, i) + ws[2, 0, i] + ws[2, 1, i]


@njit(**_kw_inline)
def _integrate(obs, mem, g, i):
    """∫e_i (memory column 4 + i) advanced by L e_i (rectangle rule, e at t_k included, as
    the TDE law's ∫e), unless actuator i saturated in the previous period (|τ_{t-L,i}| >=
    G_ISAT): conditional-integration anti-windup.  Returns the integral."""
    ie = mem[4 + i]
    if abs(obs[TAU0 + i]) < g[G_ISAT]:
        ie += g[G_L] * (obs[TH0 + i] - obs[QD0 + i])
        mem[4 + i] = ie
    return ie


@njit(**_kw_inline)
def ismc_row(obs, mem, g, p, ws, W, off, tau):
    """Integral SMC: s = ė + 2λ e + λ² ∫e, τ = M̂ (Θ̈_d - 2λ ė - λ² e) + Ĉ Θ̇ + Ĝ
    - k sat(s / Φ_b) (ṡ = 0 on the nominal model gives the equivalent control); ∫e by
    :func:`_integrate`; a row whose model fails holds τ_{t-L} (∫e not advanced).  ``off``:
    the acceleration offset added to the command's acceleration (as in SMC)."""
    if not model_or_hold(p, obs, mem, ws, W, tau):
        return
    lam = g[G_LAM]
    lam2 = lam * lam
    M, v = ws[0], ws[3, 0]
    for j in range(4):
        v[j] = (obs[QDDD0 + j] - 2.0 * lam * (obs[THD0 + j] - obs[QDD0 + j])
                - lam2 * (obs[TH0 + j] - obs[QD0 + j])) + off[j]
    for i in range(4):
        ie = _integrate(obs, mem, g, i)
        e = obs[TH0 + i] - obs[QD0 + i]
        ed = obs[THD0 + i] - obs[QDD0 + i]
        sv = ed + 2.0 * lam * e + lam2 * ie
        tau[i] = (_mv(M, v, i) + ws[2, 0, i] + ws[2, 1, i]
                  - g[G_K] * _clip(sv / g[G_BOUNDARY], -1.0, 1.0))


@njit(**_kw_inline)
def pidctc_row(obs, mem, g, p, ws, W, off, tau):
    """Computed torque with integral action: τ = M̂ (Θ̈_d - K_d ė - K_p e - K_i ∫e) + Ĉ Θ̇
    + Ĝ; ∫e by :func:`_integrate`; a row whose model fails holds τ_{t-L}.  ``off``: the
    acceleration offset added to the acceleration command (as in CTC)."""
    if not model_or_hold(p, obs, mem, ws, W, tau):
        return
    M, v = ws[0], ws[3, 0]
    for j in range(4):
        ie = _integrate(obs, mem, g, j)
        e = obs[TH0 + j] - obs[QD0 + j]
        ed = obs[THD0 + j] - obs[QDD0 + j]
        v[j] = (obs[QDDD0 + j] - g[G_KD] * ed - g[G_KP] * e - g[G_KI] * ie) + off[j]
    for i in range(4):
        tau[i] = _mv(M, v, i) + ws[2, 0, i] + ws[2, 1, i]


@njit(**_kw_inline)
def pid_row(obs, mem, g, p, ws, W, off, tau):
    """Joint PID with gravity feed-forward: τ = Ĝ(Θ) - K_p e - K_d ė - K_i ∫e (no model
    of inertia or Coriolis terms); ∫e by :func:`_integrate`; a row whose model fails holds
    τ_{t-L}.  ``off``: an acceleration offset enters as the torque M̂ off (the nominal
    inertia, as in CTC)."""
    if not model_or_hold(p, obs, mem, ws, W, tau):
        return
    for i in range(4):
        ie = _integrate(obs, mem, g, i)
        e = obs[TH0 + i] - obs[QD0 + i]
        ed = obs[THD0 + i] - obs[QDD0 + i]
        tau[i] = ws[2, 1, i] - g[G_KP] * e - g[G_KD] * ed - g[G_KI] * ie + _mv(ws[0], off, i)


@njit(**_kw_inline)
def law_row(kind, obs, mem, g, p, ws, W, tau):
    """The law ``kind`` (KIND_*) on one row (ws, W: :func:`new_scratch`, the robot
    kernels' scratch)."""
    law_row_accel(kind, obs, mem, g, p, ws, W, _ZERO4, tau)


@njit(**_kw_inline)
def law_row_accel(kind, obs, mem, g, p, ws, W, off, tau):
    """:func:`law_row` with the acceleration offset ``off`` (4,) [rad/s²] added to the
    law's acceleration command (Eq. 35's v; SMC's and CTC's M̂-multiplied command)."""
    if kind == KIND_TDE:
        tde_row_accel(obs, mem, g, off, tau)
    elif kind == KIND_SMC:
        smc_row_accel(obs, mem, g, p, ws, W, off, tau)
    elif kind == KIND_CTC:
        ctc_row_accel(obs, mem, g, p, ws, W, off, tau)
    elif kind == KIND_ISMC:
        ismc_row(obs, mem, g, p, ws, W, off, tau)
    elif kind == KIND_PIDCTC:
        pidctc_row(obs, mem, g, p, ws, W, off, tau)
    else:
        pid_row(obs, mem, g, p, ws, W, off, tau)


@njit(**_kw_inline)
def action_row(tau, g, act):
    """Normalised action τ / τ_max clipped to [-1, 1]."""
    tau_max = g[G_TAU_MAX]
    for i in range(4):
        act[i] = _clip(tau[i] / tau_max, -1.0, 1.0)


@njit(**_kw_inline)
def _restart(n, START, MEM, INIT):
    """Row n of the memory restarts from INIT where START[n] is set."""
    if START[n]:
        for c in range(INIT.shape[0]):
            MEM[n, c] = INIT[c]


@njit(**_kw)
def predict_rows_accel(kind, OBS, MEM, START, INIT, g, p, ws, OFF, TAU, ACT):
    """One control period of the law ``kind`` on every row: rows with START set restart
    from the memory row INIT; writes the torque TAU and the action ACT (N, 4).  OFF[n]
    (N, 4) [rad/s²] is added to each row's acceleration command (:func:`law_row_accel`);
    OFF with no rows (:data:`NO_OFFSET`): the law alone."""
    # Row views of arrays without reference counts, and the TDE laws (model-free, a few
    # dozen flops and 8 pow per row) in a loop of their own, not behind the per-row
    # dispatch (together 29 % of the serial law at N = 1024 when they were made, the same
    # bits).
    O, M, T, A = unowned(OBS), unowned(MEM), unowned(TAU), unowned(ACT)
    F = unowned(OFF)
    has_off = F.shape[0] > 0
    Z = np.zeros(4)  # the offset of a law run without one (x + 0.0 == x, as _ZERO4)
    if kind == KIND_TDE:
        for n in range(O.shape[0]):
            _restart(n, START, M, INIT)
            tde_row_accel(O[n], M[n], g, F[n] if has_off else Z, T[n])
            action_row(T[n], g, A[n])
        return
    W = K.new_model_scratch()
    for n in range(O.shape[0]):
        _restart(n, START, M, INIT)
        law_row_accel(kind, O[n], M[n], g, p, ws, W, F[n] if has_off else Z, T[n])
        action_row(T[n], g, A[n])


PREDICT_LAYOUT = (F8_2D, F8_2D, B1_1D, F8_1D, F8_1D, F8_1D, F8_3D, F8_2D, F8_2D, F8_2D)
"""(dtype, ndim) of the rows of :func:`predict_table`'s table: the arguments OBS .. ACT of
:func:`predict_rows_accel`, in its order."""


@njit(**_kw)
def predict_table(TAB, kind, fresh):
    """:func:`predict_rows_accel` on one row, its 10 arrays given as one array table
    (:mod:`schonflies_env.robot.array_table`, layout :data:`PREDICT_LAYOUT`; the caller keeps
    the buffers): the single-observation ``predict`` hands over one array instead of 10.
    ``fresh``: the row restarts from INIT (START[0] is set to it)."""
    START = b1_1d(TAB, 2)
    START[0] = fresh
    predict_rows_accel(kind, f8_2d(TAB, 0), f8_2d(TAB, 1), START, f8_1d(TAB, 3),
                       f8_1d(TAB, 4), f8_1d(TAB, 5), f8_3d(TAB, 6), f8_2d(TAB, 7),
                       f8_2d(TAB, 8), f8_2d(TAB, 9))


@njit(parallel=True, **_kw)
def predict_rows_parallel(kind, OBS, MEM, START, INIT, g, p, OFF, TAU, ACT, n_chunks):
    """One call of :func:`predict_rows_accel` per contiguous chunk of rows, ``n_chunks`` of
    them on numba's threads, each with its own scratch: the same bits as one serial call
    (rows are independent)."""
    n = OBS.shape[0]
    for c in prange(n_chunks):
        lo = c * n // n_chunks
        hi = (c + 1) * n // n_chunks
        ws = new_scratch()
        predict_rows_accel(kind, OBS[lo:hi], MEM[lo:hi], START[lo:hi], INIT, g, p, ws,
                           OFF[lo:hi] if OFF.shape[0] > 0 else OFF, TAU[lo:hi], ACT[lo:hi])


@njit(**_kw_inline)
def residual_row(obs, mem, g, p, ws, W, raw, filt):
    """TDE residual of Eq. 42 at the previous sample, R = M̂ Θ̈ + Ĉ Θ̇ + Ĝ - τ_{t-L} with
    Θ̈ ≈ (Θ̇_t - Θ̇_{t-L}) / L and the model at (Θ, Θ̇)_{t-L}, and its low-pass filter
    r_f += α (R - r_f).  R = 0 at an episode's first sample, NaN where the model fails."""
    if mem[16] > 0.0:
        L = g[G_L]
        ok = nominal_model(p, mem[0:4], mem[4:8], mem[8:12], ws, W)
        M, v = ws[0], ws[3, 0]
        for j in range(4):
            v[j] = (obs[THD0 + j] - mem[4 + j]) / L
        for i in range(4):
            r = _mv(M, v, i) + ws[2, 0, i] + ws[2, 1, i] - obs[TAU0 + i] if ok else np.nan
            raw[i] = r
            rf = mem[12 + i]
            mem[12 + i] = rf + g[G_ALPHA] * (r - rf)
    else:
        for i in range(4):
            raw[i] = 0.0
    for i in range(8):
        mem[i] = obs[TH0 + i]
    mem[16] = 1.0
    for i in range(4):
        filt[i] = mem[12 + i]


@njit(**_kw)
def residual_rows(OBS, MEM, g, p, ws, RAW, FILT):
    """residual_row on every row."""
    W = K.new_model_scratch()
    for n in range(OBS.shape[0]):
        residual_row(OBS[n], MEM[n], g, p, ws, W, RAW[n], FILT[n])


SOURCES = (Path(__file__), *K.SOURCES)
"""Files whose code the kernels of this module hold (for the cache stamp)."""

__all__ = ["KIND_CTC", "KIND_ISMC", "KIND_PID", "KIND_PIDCTC", "KIND_SMC", "KIND_TDE",
           "NO_OFFSET", "N_GAINS", "PREDICT_LAYOUT", "law_row", "law_row_accel", "new_scratch",
           "predict_rows_accel", "predict_rows_parallel", "predict_table", "residual_row",
           "residual_rows", "sig", "sig_array", "tde_estimate_rows"]
