"""Compiled kernels: the one implementation of the robot's kinematics and dynamics.

The geometry of one arm (IK, the rows of J_X and J_theta, the velocity-product term) is
written once, as scalar functions inlined into every caller (``arm_ik``, ``arm_row``,
``arm_bias``).  The plant's hot path (``accel_block``, ``rk4_block``, ``measure_block``,
``control_step_block``) runs a *block* of robots in structure-of-arrays layout, with
branch-free loops over the block's columns that compile to SIMD; one robot is a block of
one, so the single environment and a batch run the same code.  The public, batched,
checked API is in :mod:`schonflies_env.robot.kinematics` and
:mod:`schonflies_env.robot.dynamics`, the
plant in :mod:`schonflies_env.sim.plant`.

Layout (docs/geometry.md).  Base frame with Z pointing down.
Arm i sits at alpha_i = (i-1) 90 deg, r_i = (cos a_i, sin a_i, 0), A_i = l1 r_i.
Upper arm u_i = cos(theta_i) r_i + sin(theta_i) Z, elbow B_i = A_i + l2 u_i.
Platform attachment C_i = P + s_i l4 x'(psi) + t_i l5 Y with x'(psi) = (cos psi, 0, -sin psi),
s = (+1, -1, -1, +1), t = (0, +1, 0, -1).  Lower link w_i = C_i - B_i, |w_i| = l3 (Eq. 3).

Notation of the kernels.  With w_i the (unnormalised) lower-link vector,
  A_i  = [w_i^T, s_i l4 w_i . x''(psi)]      (l3 times row i of J_X, Eq. 6)
  b_i  = l2 w_i . u_i'(theta_i)              (l3 times J_theta,ii, Eq. 6)
so that A Xdot = diag(b) thetadot (Eq. 6) and, differentiating once more,
  A Xddot - diag(b) thetaddot = q,
  q_i = -|w_i'|^2 + s_i l4 psidot^2 (w_i . x') - l2 thetadot_i^2 (w_i . u_i),
i.e. Jdot thetadot = A^-1 q.  The dynamics (Eq. 16, with G's sign fixed) in task space:
  Lambda Xddot = A^T y + [0, 0, m_e g, 0] + F_ext,
  Lambda = M_e + I_a A^T diag(b)^-2 A,   y_i = ((tau_i - G_a,i) + I_a q_i / b_i) / b_i,
which needs no matrix inverse but one 4x4 Cholesky solve.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from schonflies_env.robot import array_table
from schonflies_env.robot.array_table import b1_1d, f8_1d, f8_2d, f8_3d, i8_1d
from schonflies_env.robot.params import (
    FK_MAX_ITER,
    FK_TOL,
    MAX_DELAY,
    N_BLOCK_PARAMS,
    P_DCMD,
    P_DMEAS,
    P_DRIVE,
    P_EPS2,
    P_ETA,
    P_FC,
    P_FSC,
    P_FV,
    P_GA,
    P_GME,
    P_IA,
    P_IEYY,
    P_IVS,
    P_L1,
    P_L2,
    P_L3,
    P_L4,
    P_L5,
    P_LAG1,
    P_LAG2,
    P_ME,
    P_QUANT,
    P_VALPHA,
)

# Status codes returned by the kernels.
OK = 0
UNREACHABLE = 1
SINGULAR = 2
NOT_CONVERGED = 3

ARM_C = np.array([1.0, 0.0, -1.0, 0.0])  # cos(alpha_i)
ARM_S = np.array([0.0, 1.0, 0.0, -1.0])  # sin(alpha_i)
PLAT_S = np.array([1.0, -1.0, -1.0, 1.0])  # s_i: side of the platform's y axis
PLAT_T = np.array([0.0, 1.0, 0.0, -1.0])  # t_i: shift along Y of arms 2 and 4

# Fault kinds (schonflies_env.sim.faults keeps the names).
F_NONE, F_BIAS, F_LOE, F_STUCK, F_DRIFT, F_INTERMITTENT, F_PAPER = range(7)
# Columns of a fault row: kind, onset, magnitude, rate, period, duty.
FK_KIND, FK_ONSET, FK_MAG, FK_RATE, FK_PERIOD, FK_DUTY = range(6)
N_FAULT_COLS = 6

# The drive train's state after a robot's true [theta, thetadot] in its row of the plant's
# joint-state array (Plant.js): periods started, the torque loop's output at the period's
# start (4), the delayed command applied this period (4), the previous quantised angle (4),
# the filtered velocity estimate (4), the command ring and the measurement ring
# (RING samples of 4 and 8 values).  docs/fidelity.md.
RING = MAX_DELAY + 1
D_K = 8
D_TF0 = 9
D_APP = 13
D_QPREV = 17
D_VF = 21
D_CRING = 25
D_MRING = D_CRING + 4 * RING
JS_DIM = D_MRING + 8 * RING
"""Columns of a row of the plant's joint-state array (true [theta, thetadot] + drive state)."""

# Serial-singularity guard on |b_i| / (l2 l3): the lower link is (nearly) in line with
# the upper arm's swing direction's normal, thetadot would blow up.
B_MIN = 1e-6

_kw = {"cache": True, "nogil": True, "error_model": "numpy"}
# The per-evaluation pieces are inlined into their callers (numba IR inlining): about a
# fifth of a control period was call overhead, not physics.
_kw_inline = {**_kw, "inline": "always"}


@njit(**_kw_inline)
def fault_torque(frows, i, t, tau, th, thd):
    """Torque delivered by actuator i given its (saturated) command tau (Eqs. 26-27, 44).

    ``frows`` is the (4, 6) fault table; row i: kind, onset, magnitude, rate, period, duty.
    The time profile is nu = 1 - exp(-rate (t - onset)) (Eq. 27), a step when rate <= 0.
    """
    kind = int(frows[i, FK_KIND])
    onset = frows[i, FK_ONSET]
    if kind == F_NONE or t < onset:
        return tau[i]
    dt = t - onset
    rate = frows[i, FK_RATE]
    nu = 1.0 - math.exp(-rate * dt) if rate > 0.0 else 1.0
    mag = frows[i, FK_MAG]
    if kind == F_BIAS:
        return tau[i] + nu * mag
    if kind == F_LOE:
        return (1.0 - nu * mag) * tau[i]
    if kind == F_STUCK:
        return tau[i] + nu * (mag - tau[i])
    if kind == F_DRIFT:
        return tau[i] + mag * dt
    if kind == F_INTERMITTENT:
        period = frows[i, FK_PERIOD]
        phase = dt - period * math.floor(dt / period)
        return tau[i] + mag if phase < frows[i, FK_DUTY] * period else tau[i]
    if kind == F_PAPER:
        return tau[i] - nu * mag * paper_phi(i, tau, th, thd)
    return math.nan


@njit(**_kw_inline)
def paper_phi(i, tau, th, thd):
    """Component i of the paper's complex fault vector phi, Eq. 44."""
    if i == 0:
        return 2.0 * th[1] ** 2 + 5.0 * thd[0] * th[2] + 14.0 * math.sin(thd[2])
    if i == 1:
        return 20.0 * th[0] ** 2 + 15.0 * thd[2] + 14.0 * math.cos(th[0])
    if i == 2:
        return 0.3 * tau[2] + 6.0 * math.cos(thd[2])
    return 0.3 * tau[3] + 6.0 * math.cos(thd[3])


# ---------------------------------------------------------------------------------------
# One arm: the geometry every path shares (scalar, inlined into its callers).
# ---------------------------------------------------------------------------------------
@njit(**_kw_inline)
def arm_ik(l1, l2, l3, l4, l5, x, y, z, cps, sps, i):
    """Closed-form inverse kinematics of arm i (Eq. 3), working branch (elbow out).

    With d = C_i - A_i, a = d . r_i, b = d . Z and K = (|d|^2 + l2^2 - l3^2) / (2 l2),
    Eq. 3 reads a cos(theta) + b sin(theta) = K, so theta = atan2(b, a) - acos(K / R),
    R = sqrt(a^2 + b^2).  Returns (reachable, cos theta_i, sin theta_i), formed with square
    roots only (the hot path never needs theta itself); NaN when out of reach.
    """
    dx = x + PLAT_S[i] * l4 * cps - l1 * ARM_C[i]
    dy = y + PLAT_T[i] * l5 - l1 * ARM_S[i]
    dz = z - PLAT_S[i] * l4 * sps
    a = dx * ARM_C[i] + dy * ARM_S[i]
    b = dz
    k = (dx * dx + dy * dy + dz * dz + l2 * l2 - l3 * l3) / (2.0 * l2)
    irr = 1.0 / math.sqrt(a * a + b * b)
    c = k * irr
    reach = abs(c) <= 1.0  # False for NaN too
    sa = math.sqrt(1.0 - c * c)
    # theta = phi0 - alpha with cos phi0 = a/R, sin phi0 = b/R, cos alpha = c
    return reach, (a * c + b * sa) * irr, (b * c - a * sa) * irr


@njit(**_kw_inline)
def arm_row(l1, l2, l4, l5, x, y, z, cps, sps, i, ct, st):
    """Lower-link vector w_i = C_i - B_i, the row entry A_i3 and b_i (Eq. 6, scaled by l3).

    A_i = [w_i^T, s_i l4 w_i . x''(psi)],  b_i = l2 w_i . u_i'(theta_i),  with
    u = ct r + st Z, u' = -st r + ct Z, x''(psi) = (-sin psi, 0, -cos psi).
    """
    wx = x + PLAT_S[i] * l4 * cps - (l1 + l2 * ct) * ARM_C[i]
    wy = y + PLAT_T[i] * l5 - (l1 + l2 * ct) * ARM_S[i]
    wz = z - PLAT_S[i] * l4 * sps - l2 * st
    a3 = PLAT_S[i] * l4 * (-wx * sps - wz * cps)
    b = l2 * (-st * (wx * ARM_C[i] + wy * ARM_S[i]) + ct * wz)
    return wx, wy, wz, a3, b


@njit(**_kw_inline)
def arm_bias(l2, l4, vx, vy, vz, vpsi, cps, sps, i, ct, st, wx, wy, wz, thd):
    """q_i of the second-order constraint, so that A Xddot - diag(b) thetaddot = q."""
    sl4 = PLAT_S[i] * l4
    # w' = Pdot + s l4 psidot x'' - l2 thetadot u'
    wdx = vx - sl4 * vpsi * sps + l2 * thd * st * ARM_C[i]
    wdy = vy + l2 * thd * st * ARM_S[i]
    wdz = vz - sl4 * vpsi * cps - l2 * thd * ct
    w_xp = wx * cps - wz * sps  # w . x'
    w_u = ct * (wx * ARM_C[i] + wy * ARM_S[i]) + st * wz  # w . u
    return (-(wdx * wdx + wdy * wdy + wdz * wdz) + sl4 * vpsi * vpsi * w_xp
            - l2 * thd * thd * w_u)


@njit(**_kw_inline)
def worse(a, b):
    """Combine two status codes: out of reach explains everything downstream of it (NaN),
    so UNREACHABLE wins over SINGULAR, which wins over OK."""
    if a == UNREACHABLE or b == UNREACHABLE:
        return UNREACHABLE
    return max(a, b)


@njit(**_kw_inline)
def serial_singular(l2, l3, b):
    """|b_i| tiny: the lower link is normal to the arm's swing, thetadot would blow up."""
    return not (abs(b) >= B_MIN * l2 * l3)


# ---------------------------------------------------------------------------------------
# Scalar helpers of the public API and the controllers' joint-space model.
# ---------------------------------------------------------------------------------------
@njit(**_kw_inline)
def ik_cs(p, X, cps, sps, ct, st):
    """cos/sin of IK (Eq. 3) for all arms; returns OK or UNREACHABLE."""
    status = OK
    for i in range(4):
        reach, ct[i], st[i] = arm_ik(p[P_L1], p[P_L2], p[P_L3], p[P_L4], p[P_L5], X[0], X[1],
                                     X[2], cps, sps, i)
        if not reach:
            status = UNREACHABLE
    return status


@njit(**_kw)
def ik(p, X, th):
    """Inverse kinematics (Eq. 3): writes theta into ``th``; returns OK or UNREACHABLE."""
    ct = np.empty(4)
    st = np.empty(4)
    status = ik_cs(p, X, math.cos(X[3]), math.sin(X[3]), ct, st)
    if status == OK:
        for i in range(4):
            th[i] = math.atan2(st[i], ct[i])
    return status


@njit(**_kw_inline)
def arm_terms(p, X, cps, sps, ct, st, A, b, w):
    """Rows A (4x4), diagonal b (4), lower-link vectors w (4x3) at pose X, joints (cos, sin).

    Returns OK, or SINGULAR when some |b_i| is (numerically) zero.
    """
    status = OK
    for i in range(4):
        wx, wy, wz, a3, bi = arm_row(p[P_L1], p[P_L2], p[P_L4], p[P_L5], X[0], X[1], X[2], cps,
                                     sps, i, ct[i], st[i])
        w[i, 0], w[i, 1], w[i, 2] = wx, wy, wz
        A[i, 0], A[i, 1], A[i, 2], A[i, 3] = wx, wy, wz, a3
        b[i] = bi
        if serial_singular(p[P_L2], p[P_L3], bi):
            status = SINGULAR
    return status


@njit(**_kw_inline)
def bias_terms(p, X, Xd, cps, sps, ct, st, thd, w, q):
    """q of the second-order constraint for all arms."""
    for i in range(4):
        q[i] = arm_bias(p[P_L2], p[P_L4], Xd[0], Xd[1], Xd[2], Xd[3], cps, sps, i, ct[i], st[i],
                        w[i, 0], w[i, 1], w[i, 2], thd[i])


@njit(**_kw)
def joint_state(p, s, th, thd):
    """theta = IK(X) and thetadot = diag(b)^-1 A Xdot (Eq. 7 inverted) for s = [X, Xdot]."""
    cps = math.cos(s[3])
    sps = math.sin(s[3])
    l1, l2, l3, l4, l5 = p[P_L1], p[P_L2], p[P_L3], p[P_L4], p[P_L5]
    for i in range(4):
        reach, ct, st = arm_ik(l1, l2, l3, l4, l5, s[0], s[1], s[2], cps, sps, i)
        if not reach:
            return UNREACHABLE
        wx, wy, wz, a3, b = arm_row(l1, l2, l4, l5, s[0], s[1], s[2], cps, sps, i, ct, st)
        if serial_singular(l2, l3, b):
            return SINGULAR
        th[i] = math.atan2(st, ct)
        thd[i] = (wx * s[4] + wy * s[5] + wz * s[6] + a3 * s[7]) / b
    return OK


# ---------------------------------------------------------------------------------------
# The plant's hot path: a block of robots in structure-of-arrays layout.  Every loop over
# the block's columns j is branch-free so that it compiles to SIMD; one robot is a block
# of one.  Columns are independent: a robot's result does not depend on its neighbours.
# ---------------------------------------------------------------------------------------
SOURCES = (Path(__file__), Path(array_table.__file__))
"""Files whose compiled code these kernels hold (for the cache stamps of their callers)."""

BLOCK = 64
"""Robots per block (the scratch fits the L1/L2 cache)."""


# Slots of a block's scratch tuple (new_block): one name per array, used by every kernel.
(BW_P, BW_S, BW_TAU, BW_FE, BW_S0, BW_KS, BW_ACC, BW_TMP, BW_XDD, BW_A, BW_QI, BW_Y, BW_ST,
 BW_STATUS, BW_MEAS, BW_ACTIVE, BW_ORIG, BW_CPS, BW_SPS) = range(19)


@njit(**_kw)
def new_block(nb):
    """Scratch of a block of ``nb`` robots (a tuple of arrays; one per thread)."""
    return (
        np.zeros((N_BLOCK_PARAMS, nb)),  # 0 P: parameters (robot and friction, lag rows)
        np.zeros((8, nb)),  # 1 S: state [X, Xdot]
        np.zeros((12, nb)),  # 2 TAU: joint torque; lag start, lag target (rows 4-7, 8-11)
        np.zeros((4, nb)),  # 3 FE: external wrench
        np.zeros((8, nb)),  # 4 S0: state at the start of the RK4 step
        np.zeros((8, nb)),  # 5 KS: RK4 slope
        np.zeros((8, nb)),  # 6 ACC: RK4 weighted sum
        np.zeros((8, nb)),  # 7 TMP: RK4 stage state
        np.zeros((4, nb)),  # 8 XDD: task acceleration
        np.zeros((4, 4, nb)),  # 9 A rows
        np.zeros((4, nb)),  # 10 QI: I_a / b_i^2
        np.zeros((4, nb)),  # 11 Y
        np.zeros(nb, dtype=np.int64),  # 12 ST: status of the current evaluation
        np.zeros(nb, dtype=np.int64),  # 13 STATUS: first failure of the step
        np.zeros((8, nb)),  # 14 MEAS: measured [theta, thetadot]
        np.zeros(nb, dtype=np.bool_),  # 15 ACTIVE
        np.zeros((8, nb)),  # 16 ORIG: state before the step
        np.zeros(nb),  # 17 CPS: cos psi
        np.zeros(nb),  # 18 SPS: sin psi
    )


BLOCK_LAYOUT = (*(array_table.F8_2D,) * 9, array_table.F8_3D, array_table.F8_2D,
                array_table.F8_2D, array_table.I8_1D, array_table.I8_1D, array_table.F8_2D,
                array_table.B1_1D, array_table.F8_2D, array_table.F8_1D, array_table.F8_1D)
"""(dtype, ndim) of :func:`new_block`'s arrays in slot order, as :func:`block_from_table`
views them (the array table checks them)."""


@njit(**_kw_inline)
def block_from_table(T, i):
    """The scratch tuple of :func:`new_block`, viewed from rows i .. i+18 of an array table
    (:mod:`schonflies_env.robot.array_table`) that holds a :func:`new_block`'s arrays."""
    return (f8_2d(T, i), f8_2d(T, i + 1), f8_2d(T, i + 2), f8_2d(T, i + 3), f8_2d(T, i + 4),
            f8_2d(T, i + 5), f8_2d(T, i + 6), f8_2d(T, i + 7), f8_2d(T, i + 8),
            f8_3d(T, i + 9), f8_2d(T, i + 10), f8_2d(T, i + 11), i8_1d(T, i + 12),
            i8_1d(T, i + 13), f8_2d(T, i + 14), b1_1d(T, i + 15), f8_2d(T, i + 16),
            f8_1d(T, i + 17), f8_1d(T, i + 18))


@njit(**_kw_inline)
def arm_in_block(Pb, S, CPS, SPS, i, j):
    """Arm i of block column j: IK and rows (arm_ik, arm_row) and the column's status."""
    l1, l2, l3, l4, l5 = Pb[P_L1, j], Pb[P_L2, j], Pb[P_L3, j], Pb[P_L4, j], Pb[P_L5, j]
    reach, ct, st = arm_ik(l1, l2, l3, l4, l5, S[0, j], S[1, j], S[2, j], CPS[j], SPS[j], i)
    wx, wy, wz, a3, b = arm_row(l1, l2, l4, l5, S[0, j], S[1, j], S[2, j], CPS[j], SPS[j], i,
                                ct, st)
    bad = SINGULAR if serial_singular(l2, l3, b) else OK
    bad = UNREACHABLE if not reach else bad
    return reach, ct, st, wx, wy, wz, a3, b, bad


@njit(**_kw_inline)
def joint_friction(Pb, j, v):
    """Friction torque of a joint turning at v [rad/s] (docs/fidelity.md):
    tau_f = f_v v + (f_c + (f_s - f_c) / (1 + (v / v_s)^2)) v / sqrt(v^2 + eps^2),
    viscous + Coulomb + Stribeck (Hess and Soom's rational form: no transcendental, so the
    block's loop stays vectorised), the sign regularised over the width eps."""
    reg = v / math.sqrt(v * v + Pb[P_EPS2, j])
    w = v * Pb[P_IVS, j]
    return Pb[P_FV, j] * v + (Pb[P_FC, j] + Pb[P_FSC, j] / (1.0 + w * w)) * reg


@njit(**_kw)  # not inlined: compiled once for RK4's four stages (half the compile, same speed)
def accel_block(Pb, S, TAU, FE, XDD, A, QI, Y, ST, CPS, SPS, nb, fric):
    """Forward dynamics in task space (Eqs. 10-16 with G = +(G_a + J^T G_p)) for a block.

    Columns j < nb of S (8, .) hold [X, Xdot]; writes Xddot into XDD and a status per
    column into ST (OK, UNREACHABLE or SINGULAR).
        Lambda Xddot = A^T y + [0, 0, m_e g, 0] + F_ext,
        Lambda = M_e + I_a A^T diag(b)^-2 A,  y_i = ((tau_i - G_a,i) + I_a q_i / b_i) / b_i.
    With ``fric`` the joint friction :func:`joint_friction` of the joint rate at this state
    is taken from tau_i (a column whose coefficients are zero gets exactly tau_i).
    """
    for j in range(nb):
        ST[j] = OK
        CPS[j] = math.cos(S[3, j])
        SPS[j] = math.sin(S[3, j])
    for i in range(4):
        for j in range(nb):
            reach, ct, st, wx, wy, wz, a3, b, bad = arm_in_block(Pb, S, CPS, SPS, i, j)
            ib = 1.0 / b
            thd = (wx * S[4, j] + wy * S[5, j] + wz * S[6, j] + a3 * S[7, j]) * ib
            q = arm_bias(Pb[P_L2, j], Pb[P_L4, j], S[4, j], S[5, j], S[6, j], S[7, j], CPS[j],
                         SPS[j], i, ct, st, wx, wy, wz, thd)
            ia = Pb[P_IA, j]
            A[i, 0, j] = wx
            A[i, 1, j] = wy
            A[i, 2, j] = wz
            A[i, 3, j] = a3
            tq = TAU[i, j] + Pb[P_GA, j] * ct
            if fric:
                tq -= joint_friction(Pb, j, thd)
            Y[i, j] = (tq + ia * q * ib) * ib
            QI[i, j] = ia * ib * ib
            ST[j] = worse(ST[j], bad)
    for j in range(nb):
        me = Pb[P_ME, j]
        # Lambda (symmetric, lower triangle) and the right-hand side.
        l00 = me
        l10 = 0.0
        l11 = me
        l20 = 0.0
        l21 = 0.0
        l22 = me
        l30 = 0.0
        l31 = 0.0
        l32 = 0.0
        l33 = Pb[P_IEYY, j]
        r0 = FE[0, j]
        r1 = FE[1, j]
        r2 = FE[2, j] + Pb[P_GME, j]
        r3 = FE[3, j]
        for i in range(4):
            a0 = A[i, 0, j]
            a1 = A[i, 1, j]
            a2 = A[i, 2, j]
            a3 = A[i, 3, j]
            qi = QI[i, j]
            yi = Y[i, j]
            l00 += qi * a0 * a0
            l10 += qi * a1 * a0
            l11 += qi * a1 * a1
            l20 += qi * a2 * a0
            l21 += qi * a2 * a1
            l22 += qi * a2 * a2
            l30 += qi * a3 * a0
            l31 += qi * a3 * a1
            l32 += qi * a3 * a2
            l33 += qi * a3 * a3
            r0 += a0 * yi
            r1 += a1 * yi
            r2 += a2 * yi
            r3 += a3 * yi
        # Cholesky L L^T of Lambda; d_k are the reciprocals of L's diagonal.
        p0 = l00
        d0 = 1.0 / math.sqrt(p0)
        c10 = l10 * d0
        c20 = l20 * d0
        c30 = l30 * d0
        p1 = l11 - c10 * c10
        d1 = 1.0 / math.sqrt(p1)
        c21 = (l21 - c20 * c10) * d1
        c31 = (l31 - c30 * c10) * d1
        p2 = l22 - c20 * c20 - c21 * c21
        d2 = 1.0 / math.sqrt(p2)
        c32 = (l32 - c30 * c20 - c31 * c21) * d2
        p3 = l33 - c30 * c30 - c31 * c31 - c32 * c32
        d3 = 1.0 / math.sqrt(p3)
        z0 = r0 * d0
        z1 = (r1 - c10 * z0) * d1
        z2 = (r2 - c20 * z0 - c21 * z1) * d2
        z3 = (r3 - c30 * z0 - c31 * z1 - c32 * z2) * d3
        x3 = z3 * d3
        x2 = (z2 - c32 * x3) * d2
        x1 = (z1 - c21 * x2 - c31 * x3) * d1
        x0 = (z0 - c10 * x1 - c20 * x2 - c30 * x3) * d0
        XDD[0, j] = x0
        XDD[1, j] = x1
        XDD[2, j] = x2
        XDD[3, j] = x3
        pd = (p0 > 0.0) and (p1 > 0.0) and (p2 > 0.0) and (p3 > 0.0)
        ST[j] = worse(ST[j], OK if pd else SINGULAR)


@njit(**_kw_inline)
def lag_torque(TAU, Pb, nb, row):
    """The torque loop's output at a stage: tau = target + (start - target) e, e the decay
    over the stage's offset (Pb row P_LAG1: half a step, P_LAG2: a whole step; the exact
    solution of the first-order lag under the held target)."""
    for i in range(4):
        for j in range(nb):
            TAU[i, j] = TAU[8 + i, j] + (TAU[4 + i, j] - TAU[8 + i, j]) * Pb[row, j]


@njit(**_kw_inline)
def rk4_block(ws, h, nsub, nb, drive):
    """nsub RK4 steps of size h of the block's state ws[BW_S] under the held torque ws[BW_TAU].

    With ``drive``: the joint friction in every evaluation, and the torque is the torque
    loop's output (:func:`lag_torque`, from rows 4-7 towards the target in rows 8-11; rows
    4-7 hold the output at the end on return).
    ws[BW_STATUS] (STATUS) gets each column's first failure; failed columns keep their state.
    """
    Pb, S, TAU, FE, S0, KS = ws[BW_P], ws[BW_S], ws[BW_TAU], ws[BW_FE], ws[BW_S0], ws[BW_KS]
    ACC, TMP, XDD, A, QI, Y = ws[BW_ACC], ws[BW_TMP], ws[BW_XDD], ws[BW_A], ws[BW_QI], ws[BW_Y]
    ST, STATUS = ws[BW_ST], ws[BW_STATUS]
    ORIG, CPS, SPS = ws[BW_ORIG], ws[BW_CPS], ws[BW_SPS]
    for j in range(nb):
        STATUS[j] = OK
    for r in range(8):
        for j in range(nb):
            ORIG[r, j] = S[r, j]
    for _ in range(nsub):
        for r in range(8):
            for j in range(nb):
                S0[r, j] = S[r, j]
                ACC[r, j] = 0.0
        for stage in range(4):
            c = 0.5 * h if stage < 3 else h
            wgt = 1.0 if (stage == 0 or stage == 3) else 2.0
            if stage == 0:  # never touch KS here: a failed column may have left NaN in it
                for r in range(8):
                    for j in range(nb):
                        TMP[r, j] = S0[r, j]
            else:
                for r in range(8):
                    for j in range(nb):
                        TMP[r, j] = S0[r, j] + c * KS[r, j]
            if drive:
                if stage == 0:
                    for i in range(4):
                        for j in range(nb):
                            TAU[i, j] = TAU[4 + i, j]
                else:
                    lag_torque(TAU, Pb, nb, P_LAG1 if stage < 3 else P_LAG2)
            accel_block(Pb, TMP, TAU, FE, XDD, A, QI, Y, ST, CPS, SPS, nb, drive)
            for j in range(nb):
                STATUS[j] = STATUS[j] if STATUS[j] != OK else ST[j]
            for r in range(4):
                for j in range(nb):
                    KS[r, j] = TMP[4 + r, j]
                    KS[4 + r, j] = XDD[r, j]
                    ACC[r, j] += wgt * TMP[4 + r, j]
                    ACC[4 + r, j] += wgt * XDD[r, j]
        for r in range(8):
            for j in range(nb):
                S[r, j] = S0[r, j] + h / 6.0 * ACC[r, j]
        if drive:  # the lag's output at the end of the step starts the next one
            for i in range(4):
                for j in range(nb):
                    TAU[4 + i, j] = TAU[i, j]
    for j in range(nb):
        if STATUS[j] != OK:
            for r in range(8):
                S[r, j] = ORIG[r, j]


@njit(**_kw_inline)
def measure_block(ws, nb):
    """Measured-free [theta, thetadot] of the block's state into ws[BW_MEAS]; failures into
    ws[BW_STATUS] (if the step itself succeeded)."""
    Pb, S = ws[BW_P], ws[BW_S]
    STATUS, MEAS, CPS, SPS = ws[BW_STATUS], ws[BW_MEAS], ws[BW_CPS], ws[BW_SPS]
    for j in range(nb):
        CPS[j] = math.cos(S[3, j])
        SPS[j] = math.sin(S[3, j])
    for i in range(4):
        for j in range(nb):
            reach, ct, st, wx, wy, wz, a3, b, bad = arm_in_block(Pb, S, CPS, SPS, i, j)
            MEAS[i, j] = math.atan2(st, ct)
            MEAS[4 + i, j] = (wx * S[4, j] + wy * S[5, j] + wz * S[6, j] + a3 * S[7, j]) / b
            STATUS[j] = STATUS[j] if STATUS[j] != OK else bad


@njit(**_kw_inline)
def drive_command(p, js, sat):
    """The command the drive applies this period (docs/fidelity.md): the saturated command
    ``sat`` enters the command ring; the one of P_DCMD periods ago (zero before the first
    arrives) is written to js[D_APP:D_APP + 4]; the period counter js[D_K] advances."""
    c = int(js[D_K])
    slot = D_CRING + 4 * (c % RING)
    for i in range(4):
        js[slot + i] = sat[i]
    src = D_CRING + 4 * ((c - int(p[P_DCMD]) + RING) % RING)
    for i in range(4):
        js[D_APP + i] = js[src + i]
    js[D_K] = c + 1.0


@njit(**_kw_inline)
def quantise(theta, q):
    """An encoder's reading of theta with the joint-side quantum q: the nearest count, so
    |reading - theta| <= q / 2."""
    return q * math.floor(theta / q + 0.5)


@njit(**_kw_inline)
def drive_measure(p, js, L, meas, noise):
    """What the drive reports at the end of the period (docs/fidelity.md), from the true
    [theta, thetadot] in js[:8]: the quantised angles and the filtered difference of
    quantised angles as the rate (exact values without an encoder quantum), through the
    measurement ring (P_DMEAS periods old), plus the scenario's noise, into ``meas``."""
    q = p[P_QUANT]
    c = int(js[D_K])
    slot = D_MRING + 8 * (c % RING)
    if q > 0.0:
        alpha = p[P_VALPHA]
        for i in range(4):
            th = quantise(js[i], q)
            vf = js[D_VF + i]
            vf += alpha * ((th - js[D_QPREV + i]) / L - vf)
            js[D_QPREV + i] = th
            js[D_VF + i] = vf
            js[slot + i] = th
            js[slot + 4 + i] = vf
    else:
        for r in range(8):
            js[slot + r] = js[r]
    src = D_MRING + 8 * ((c - int(p[P_DMEAS]) + RING) % RING)
    for r in range(8):
        meas[r] = js[src + r] + noise[r]


@njit(**_kw)  # not inlined: one compiled period shared by Plant.step and the episode kernel
def control_step_block(P, S, JS, TCMD, t, F, FEXT, tau_max, h, nsub, NOISE, MEAS, TOUT, STATUS,
                       n0, nb, ws):
    """One control period of robots n0 .. n0+nb-1 whose ws[BW_ACTIVE] (ACTIVE) is set.

    Per robot: saturate the command TCMD[n] (|tau_i| <= tau_max), evaluate its fault at the
    sampling instant t[n] from the true state JS[n] (held over the period, docs/model.md),
    then integrate the block, measure it (JS[n] = true [theta, thetadot]) and add the noise:
    MEAS[n] = JS[n] + NOISE[n].  TOUT[n] = [saturated command, delivered torque].
    A robot with a drive train (P[n, P_DRIVE], docs/fidelity.md) applies its delayed command
    (:func:`drive_command`), its joint sees the torque loop's output times the gear
    efficiency, minus the joint friction, and it reports :func:`drive_measure`.
    STATUS[n]: OK or why the step failed (then S[n] and JS[n] are unchanged).
    Inactive columns are integrated from a copy of column 0's data and never written back.
    """
    Pb, Sb, TAU, FE = ws[BW_P], ws[BW_S], ws[BW_TAU], ws[BW_FE]
    ACTIVE = ws[BW_ACTIVE]
    drive = False
    for j in range(nb):
        drive = drive or (ACTIVE[j] and P[n0 + j, P_DRIVE] != 0.0)
    src = n0
    for j in range(nb):
        n = n0 + j
        if ACTIVE[j]:
            src = n
        else:
            n = src  # any valid robot: the column is computed and discarded
        for r in range(N_BLOCK_PARAMS):
            Pb[r, j] = P[n, r]
        for r in range(8):
            Sb[r, j] = S[n, r]
        for i in range(4):
            FE[i, j] = FEXT[n, i]
        if ACTIVE[j]:
            for i in range(4):
                c = TCMD[n, i]
                TOUT[n, i] = tau_max if c > tau_max else (-tau_max if c < -tau_max else c)
            th = JS[n, :4]
            thd = JS[n, 4:8]
            cmd = TOUT[n, :4]
            if P[n, P_DRIVE] != 0.0:
                drive_command(P[n], JS[n], cmd)
                cmd = JS[n, D_APP:D_APP + 4]
            for i in range(4):
                TOUT[n, 4 + i] = fault_torque(F[n], i, t[n], cmd, th, thd)
        for i in range(4):
            TAU[i, j] = TOUT[n, 4 + i]
        if drive:  # the torque loop runs from its last output towards eta x delivered
            on = P[n, P_DRIVE] != 0.0 and Pb[P_LAG2, j] > 0.0  # (an instant loop: the target)
            for i in range(4):
                tgt = Pb[P_ETA, j] * TOUT[n, 4 + i]
                TAU[8 + i, j] = tgt
                TAU[4 + i, j] = JS[n, D_TF0 + i] if on else tgt
    rk4_block(ws, h, nsub, nb, drive)
    measure_block(ws, nb)
    ST, MB = ws[BW_STATUS], ws[BW_MEAS]
    L = h * nsub
    for j in range(nb):
        if not ACTIVE[j]:
            continue
        n = n0 + j
        STATUS[n] = ST[j]
        if ST[j] != OK:
            continue
        for r in range(8):
            S[n, r] = Sb[r, j]
            JS[n, r] = MB[r, j]
        if drive and P[n, P_DRIVE] != 0.0:
            for i in range(4):
                JS[n, D_TF0 + i] = TAU[4 + i, j]
            drive_measure(P[n], JS[n], L, MEAS[n], NOISE[n])
        else:
            for r in range(8):
                MEAS[n, r] = MB[r, j] + NOISE[n, r]


@njit(**_kw)
def new_model_scratch():
    """Scratch of :func:`joint_model_ws` / :func:`fk_newton_ws` (one per thread): a 4x4
    matrix, the 4x5 elimination tableau of :func:`solve4_into`, the lower-link vectors
    (4x3) and nine 4-vectors."""
    return np.empty((4, 4)), np.empty((4, 5)), np.empty((4, 3)), np.empty((9, 4))


@njit(**_kw)
def fk_newton(p, th, X, tol, max_iter):
    """Forward kinematics by Newton's method on the four constraints f_i = |w_i|^2 - l3^2.

    X holds the warm start on entry and the solution on exit.  d f / d X = 2 A (Eq. 6).
    Returns (status, iterations).
    """
    return fk_newton_ws(p, th, X, tol, max_iter, new_model_scratch())


@njit(**_kw_inline)
def fk_newton_ws(p, th, X, tol, max_iter, W):
    """:func:`fk_newton` in the caller's scratch W (:func:`new_model_scratch`): no allocation."""
    l1, l2, l3, l4, l5 = p[P_L1], p[P_L2], p[P_L3], p[P_L4], p[P_L5]
    A, T = W[0], W[1]
    f, dx, cth, sth = W[3][0], W[3][1], W[3][2], W[3][3]
    for i in range(4):
        cth[i] = math.cos(th[i])
        sth[i] = math.sin(th[i])
    for it in range(max_iter + 1):
        cps = math.cos(X[3])
        sps = math.sin(X[3])
        fmax = 0.0
        for i in range(4):
            wx, wy, wz, a3, _ = arm_row(l1, l2, l4, l5, X[0], X[1], X[2], cps, sps, i, cth[i],
                                        sth[i])
            f[i] = 0.5 * (wx * wx + wy * wy + wz * wz - l3 * l3)
            A[i, 0], A[i, 1], A[i, 2], A[i, 3] = wx, wy, wz, a3
            fmax = max(fmax, abs(f[i]))
        if fmax <= tol * l3 * l3:
            return OK, it
        if it == max_iter:
            break
        if not solve4_into(A, f, dx, T):
            return SINGULAR, it
        for j in range(4):
            X[j] -= dx[j]
        if not (abs(X[0]) < 1e3):
            break
    return NOT_CONVERGED, max_iter


@njit(**_kw)
def solve4(A, rhs, out):
    """Solve A out = rhs (4x4) by Gaussian elimination with partial pivoting; A is copied."""
    return solve4_into(A, rhs, out, np.empty((4, 5)))


@njit(**_kw)
def solve4_into(A, rhs, out, M):
    """:func:`solve4` with the caller's 4x5 tableau M (no allocation)."""
    for i in range(4):
        for j in range(4):
            M[i, j] = A[i, j]
        M[i, 4] = rhs[i]
    scale = 0.0
    for i in range(4):
        for j in range(4):
            scale = max(scale, abs(A[i, j]))
    for c in range(4):
        piv = c
        for r in range(c + 1, 4):
            if abs(M[r, c]) > abs(M[piv, c]):
                piv = r
        if not (abs(M[piv, c]) > 1e-14 * scale):
            return False
        if piv != c:
            for j in range(5):
                M[c, j], M[piv, j] = M[piv, j], M[c, j]
        for r in range(c + 1, 4):
            fct = M[r, c] / M[c, c]
            for j in range(c, 5):
                M[r, j] -= fct * M[c, j]
    for i in range(3, -1, -1):
        s = M[i, 4]
        for j in range(i + 1, 4):
            s -= M[i, j] * out[j]
        out[i] = s / M[i, i]
    return True


@njit(**_kw)
def joint_model(p, th, thd, X, M, cqd, G, J, Jdqd):
    """Joint-space model at measured joints (Eq. 16 with the sign of G fixed).

    Solves forward kinematics warm-started from X (updated in place), then writes
    M = I_a + J^T M_e J, C thetadot = J^T M_e Jdot thetadot, G = G_a + J^T G_p,
    J = J_X^-1 J_theta and Jdot thetadot.  Returns a status code.
    """
    return joint_model_ws(p, th, thd, X, M, cqd, G, J, Jdqd, new_model_scratch())


@njit(**_kw)
def joint_model_ws(p, th, thd, X, M, cqd, G, J, Jdqd, W):
    """:func:`joint_model` in the caller's scratch W (:func:`new_model_scratch`): the
    controllers' hot path allocates nothing."""
    st, _ = fk_newton_ws(p, th, X, FK_TOL, FK_MAX_ITER, W)
    if st != OK:
        return st
    return joint_model_at_ws(p, X, th, thd, M, cqd, G, J, Jdqd, W)


@njit(**_kw)
def joint_model_at(p, X, th, thd, M, cqd, G, J, Jdqd):
    """joint_model given the pose X that matches th (no forward kinematics)."""
    return joint_model_at_ws(p, X, th, thd, M, cqd, G, J, Jdqd, new_model_scratch())


@njit(**_kw_inline)
def velocity_maps_ws(p, X, th, thd, J, Jdqd, W):
    """J = J_X^-1 J_θ (Eq. 7) and J̇ Θ̇ (the derivative of Eq. 7) at the pose X that matches
    th, in the caller's scratch W; leaves cos θ_i in W[3][2].  Returns a status code."""
    A, T, w = W[0], W[1], W[2]
    V = W[3]
    ct, sn, b, q, col, Xd, e = V[2], V[3], V[4], V[5], V[6], V[7], V[8]
    for i in range(4):
        ct[i] = math.cos(th[i])
        sn[i] = math.sin(th[i])
    cps = math.cos(X[3])
    sps = math.sin(X[3])
    st = arm_terms(p, X, cps, sps, ct, sn, A, b, w)
    if st != OK:
        return st
    for k in range(4):
        for j in range(4):
            e[j] = 0.0
        e[k] = b[k]
        if not solve4_into(A, e, col, T):
            return SINGULAR
        for j in range(4):
            J[j, k] = col[j]
    for j in range(4):
        s = 0.0
        for k in range(4):
            s += J[j, k] * thd[k]
        Xd[j] = s
    bias_terms(p, X, Xd, cps, sps, ct, sn, thd, w, q)
    if not solve4_into(A, q, Jdqd, T):
        return SINGULAR
    return OK


@njit(**_kw_inline)
def joint_model_at_ws(p, X, th, thd, M, cqd, G, J, Jdqd, W):
    """:func:`joint_model_at` in the caller's scratch W (no allocation)."""
    st = velocity_maps_ws(p, X, th, thd, J, Jdqd, W)
    if st != OK:
        return st
    ct = W[3][2]
    me, ieyy, ia = p[P_ME], p[P_IEYY], p[P_IA]
    for i in range(4):
        for k in range(4):
            s = 0.0
            for j in range(3):
                s += J[j, i] * J[j, k]
            s = me * s + ieyy * J[3, i] * J[3, k]
            M[i, k] = s + (ia if i == k else 0.0)
        s = 0.0
        for j in range(3):
            s += J[j, i] * Jdqd[j]
        cqd[i] = me * s + ieyy * J[3, i] * Jdqd[3]
        G[i] = -p[P_GA] * ct[i] - p[P_GME] * J[2, i]
    return OK


@njit(**_kw)
def joint_model_batch(p, TH, THD, X, M, CQD, G, J, JDQD, STATUS, solve_fk):
    """joint_model (solve_fk=True, X is the warm start) or joint_model_at over a batch."""
    for n in range(TH.shape[0]):
        if solve_fk:
            STATUS[n] = joint_model(p, TH[n], THD[n], X[n], M[n], CQD[n], G[n], J[n], JDQD[n])
        else:
            STATUS[n] = joint_model_at(p, X[n], TH[n], THD[n], M[n], CQD[n], G[n], J[n], JDQD[n])


@njit(**_kw)
def jdot_thetadot_batch(p, X, TH, THD, JDQD, STATUS):
    """J̇ Θ̇ over a batch of poses X with their joints TH and rates THD (the reference's
    joint acceleration needs only this: a small kernel, compiled in a fraction of the time
    of :func:`joint_model_batch`)."""
    W = new_model_scratch()
    J = np.empty((4, 4))
    for n in range(X.shape[0]):
        STATUS[n] = velocity_maps_ws(p, X[n], TH[n], THD[n], J, JDQD[n], W)


@njit(**_kw)
def ik_batch(p, X, TH, STATUS):
    for n in range(X.shape[0]):
        STATUS[n] = ik(p, X[n], TH[n])


@njit(**_kw)
def fk_batch(p, TH, X, tol, max_iter, STATUS, ITERS):
    for n in range(TH.shape[0]):
        STATUS[n], ITERS[n] = fk_newton(p, TH[n], X[n], tol, max_iter)


@njit(**_kw)
def arm_terms_batch(p, X, TH, A, B, STATUS):
    w = np.empty((4, 3))
    for n in range(X.shape[0]):
        STATUS[n] = arm_terms(p, X[n], math.cos(X[n, 3]), math.sin(X[n, 3]), np.cos(TH[n]),
                              np.sin(TH[n]), A[n], B[n], w)


@njit(**_kw)
def task_accel_batch(p, X, XD, TAU, FEXT, XDD, TH, THD, STATUS):
    """Task-space forward dynamics of poses X (N, 4), velocities XD, torques TAU, wrenches
    FEXT, for one robot p: the plant's own accel_block, block by block.  Writes XDD, and
    theta, thetadot into TH, THD; STATUS per row."""
    n_env = X.shape[0]
    ws = new_block(min(BLOCK, max(n_env, 1)))
    Pb, Sb, TAU_b, FE = ws[BW_P], ws[BW_S], ws[BW_TAU], ws[BW_FE]
    XDDb, A, QI, Y, ST = ws[BW_XDD], ws[BW_A], ws[BW_QI], ws[BW_Y], ws[BW_ST]
    CPS, SPS = ws[BW_CPS], ws[BW_SPS]
    for n0 in range(0, n_env, BLOCK):
        nb = min(BLOCK, n_env - n0)
        for j in range(nb):
            n = n0 + j
            for r in range(10):
                Pb[r, j] = p[r]
            for r in range(4):
                Sb[r, j] = X[n, r]
                Sb[4 + r, j] = XD[n, r]
                TAU_b[r, j] = TAU[n, r]
                FE[r, j] = FEXT[n, r]
        accel_block(Pb, Sb, TAU_b, FE, XDDb, A, QI, Y, ST, CPS, SPS, nb, False)
        for j in range(nb):
            n = n0 + j
            STATUS[n] = ST[j]
            for r in range(4):
                XDD[n, r] = XDDb[r, j]
            if ST[j] == OK:
                STATUS[n] = joint_state(p, Sb[:, j].copy(), TH[n], THD[n])
