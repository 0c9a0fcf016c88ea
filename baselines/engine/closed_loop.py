"""The compiled closed loop of :mod:`baselines.engine.runner` (its own module: numba's cache of a
function is keyed on its file, so editing the runner's Python leaves this one cached).

Per control period of each episode of a chunk: the episode's compiled law
(:func:`controllers.kernels.law_row`: ANFITSM-TDE Eqs. 29, 33-35, Hsia, Jin, SMC, CTC), then
the environment's own compiled step
(:func:`schonflies_env.task.episode.episode_step_ws`: plant, Eq. 45 sums, termination),
then the effort measures, the TDE residual of Eq. 42 and the logs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers import kernels as CK
from schonflies_env.robot import kernels as K
from schonflies_env.robot.array_table import unowned
from schonflies_env.task.episode import (
    CFG_TAU_MAX,
    FL_TERM,
    FL_TRUNC,
    OUT_PERIODS,
    OUT_REWARD,
    RC_OK,
    episode_scratch,
    episode_step_ws,
)

LIMIT_FRACTION = 1.0 - 1e-12  # |τ| >= τ_max (1 - 1e-12): at the limit (as metrics.effort_measures)

_kw = {"cache": True, "nogil": True, "error_model": "numpy"}
RC_NOISE = 10  # a noise stream ran out inside a call (the driver refills before each call)


@njit(inline="always", **_kw)
def _account(OUT, FLAGS, KIDX, TOUT, JS, OBS, RET, LOSTK, TPREV, TV, NLIM, lim, use_res, RMEM,
             RG, RP, cws, W, raw, filt, LRAW, LRF, LOBS, LTRUE, LTOR, LDEL, LTASK, base):
    """After a period of the chunk: per episode stepped, its return, its loss, the effort
    measures (TV from its second period, samples at the limit), the TDE residual and the
    logs at [step, base + j] (inlined into :func:`loop_chunk`)."""
    for j in range(OUT.shape[0]):
        if OUT[j, OUT_PERIODS] == 0.0:
            continue  # had ended: not stepped
        k = KIDX[j]
        n = base + j
        RET[j] += OUT[j, OUT_REWARD]  # the environment's own reward, charge included
        if FLAGS[j, FL_TERM] != 0:
            LOSTK[j] = k
            continue
        for i in range(4):
            u = TOUT[j, i]
            if k >= 2:
                TV[j, i] += abs(u - TPREV[j, i])
            TPREV[j, i] = u
            if abs(u) >= lim:
                NLIM[j, i] += 1
        if use_res:
            CK.residual_row(OBS[j], RMEM[j], RG, RP, cws, W, raw, filt)
            if LRAW.shape[0] > 0:
                for i in range(4):
                    LRAW[k, n, i] = raw[i]
                    LRF[k, n, i] = filt[i]
        if LOBS.shape[0] > 0:
            for c in range(OBS.shape[1]):
                LOBS[k, n, c] = OBS[j, c]
        if LTRUE.shape[0] > 0:
            for c in range(8):
                LTRUE[k, n, c] = JS[j, c]
        if LTOR.shape[0] > 0:
            for i in range(4):
                LTOR[k, n, i] = TOUT[j, i]
        if LDEL.shape[0] > 0:
            for i in range(4):
                LDEL[k, n, i] = TOUT[j, 4 + i]
        if LTASK.shape[0] > 0:
            for i in range(4):
                LTASK[k, n, i] = OUT[j, 4 + i]


@njit(**_kw)
def loop_chunk(P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, PST, OBS, OUT, FLAGS, REF,
               CFG,
               KIND, GAINS, PNOM, MEM, RG, RP, RMEM, use_res, TPREV, TV, NLIM, LOSTK, RET,
               LOBS, LTRUE, LTOR, LDEL, LTASK, LMEM, LRAW, LRF, base, periods):
    """``periods`` control periods of the episodes of one chunk, each under its own law.

    The first 17 arguments are :class:`~schonflies_env.task.episode.EpisodeBatch`'s kernel
    arguments restricted to the chunk's rows (REF and CFG shared).  Per episode j: law
    KIND[j] with gains GAINS[j], nominal parameters PNOM[j] and memory MEM[j]; the
    residual generator (gains RG, nominal RP, memory RMEM[j]) if ``use_res``.  Each period
    evaluates every running episode's law, then steps the chunk with the environment's own
    compiled step (:func:`~schonflies_env.task.episode.episode_step_ws`, one period,
    ended episodes skipped).  Accumulates, per period whose episode was not lost there, the
    total variation TV and the count NLIM of samples at the limit of the saturated command
    (TPREV: the previous one); LOSTK[j] = the step at which it was lost; RET[j] sums the
    episode's rewards (its return, the termination charge included).  Logs (K+1, N, ·)
    of the whole batch (first dimension 0: not logged) are written at [step, base + j].
    Returns RC_OK, or an error code (the plant has not been stepped in that period).
    """
    # Views without reference counts of everything the per-row loops touch (the caller
    # holds the arrays): no row view or kernel call pays two atomic operations.
    P, S, JS, ACT, KIDX, F, FEXT = (unowned(P), unowned(S), unowned(JS), unowned(ACT),
                                    unowned(KIDX), unowned(F), unowned(FEXT))
    NBLK, NPOS, NOISY, TOUT, PST, OBS = (unowned(NBLK), unowned(NPOS), unowned(NOISY),
                                         unowned(TOUT), unowned(PST), unowned(OBS))
    OUT, FLAGS, REF, CFG = unowned(OUT), unowned(FLAGS), unowned(REF), unowned(CFG)
    KIND, GAINS, PNOM, MEM, RMEM = (unowned(KIND), unowned(GAINS), unowned(PNOM), unowned(MEM),
                                    unowned(RMEM))
    TPREV, TV, NLIM, LOSTK, RET = (unowned(TPREV), unowned(TV), unowned(NLIM), unowned(LOSTK),
                                   unowned(RET))
    n_env = S.shape[0]
    cws = CK.new_scratch()
    W = K.new_model_scratch()
    tau = np.empty(4)
    raw = np.empty(4)
    filt = np.empty(4)
    lim = CFG[CFG_TAU_MAX] * LIMIT_FRACTION
    block = NBLK.shape[1]
    TC, T, NOISE, A2, RSUM, DONE = episode_scratch(n_env)  # once, not per period
    ews = K.new_block(min(K.BLOCK, n_env))
    # Non-literal (int64, bool) arguments: the step's body is inlined here, and its compiled
    # callees (_validate) keep the signature the environment uses instead of compiling a
    # specialisation for the literals.
    one = np.int64(1)
    skip_ended = n_env >= 0
    for _ in range(periods):
        running = False
        for j in range(n_env):
            if FLAGS[j, FL_TERM] != 0 or FLAGS[j, FL_TRUNC] != 0:
                continue
            running = True
            if NOISY[j] and NPOS[j] + 1 > block:
                return RC_NOISE
        if not running:
            return RC_OK
        for j in range(n_env):
            if FLAGS[j, FL_TERM] != 0 or FLAGS[j, FL_TRUNC] != 0:
                continue
            g = GAINS[j]
            CK.law_row(KIND[j], OBS[j], MEM[j], g, PNOM[j], cws, W, tau)
            CK.action_row(tau, g, ACT[j])
            if LMEM.shape[0] > 0:
                k = KIDX[j]
                for c in range(MEM.shape[1]):
                    LMEM[k, base + j, c] = MEM[j, c]
        rc = episode_step_ws(P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, PST, OBS,
                             OUT, FLAGS, REF, CFG, one, skip_ended, TC, T, NOISE, A2, RSUM, DONE,
                             ews)
        if rc != RC_OK:
            return rc
        _account(OUT, FLAGS, KIDX, TOUT, JS, OBS, RET, LOSTK, TPREV, TV, NLIM, lim, use_res,
                 RMEM, RG, RP, cws, W, raw, filt, LRAW, LRF, LOBS, LTRUE, LTOR, LDEL, LTASK,
                 base)
    return RC_OK


__all__ = ["LIMIT_FRACTION", "RC_NOISE", "loop_chunk"]
