"""The pick-and-place reference of Section 5 (Eqs. 17-25): quintic B-splines, task and joint space.

Pipeline (data flows one way)::

    (k1, k2) --Eq. 19/20--> knot vector --via points + end conditions--> control points Q (Eq. 17)
    --Eqs. 21/22--> s, s', s'', s''' on tau in [0, 1]
    --Eq. 23 + placement + psi profile--> X(t), Xd(t), Xdd(t) in the base frame
    --IK, J^-1, Jdot--> Theta_d, Theta_dot_d, Theta_ddot_d

The normalised profiles s_u(tau) (horizontal) and s_v(tau) (vertical) share one knot vector
(Eq. 19), ``{0 x6, t7, t8, t9, t10, t11, 1 x6}``, in the symmetric layout

    t9 = 1/2,  t8 = k1 t9,  t7 = k2 t8,  t10 = 1 - t8,  t11 = 1 - t7        (Eq. 20)

Via points P1..P5 sit at tau = 0, t8, t9, t10, 1; t7 and t11 carry the two *virtual* points.
With degree q = 5 and f = 5 via points there are m = 2(q+1)+f = 17 knots and n = q+f+1 = 11
control points, fixed by 5 interpolation conditions plus zero velocity, acceleration and jerk at
both ends (6 conditions): 11 equations, 11 unknowns (docs/trajectory.md).

The base frame's Z axis points *down* (docs/geometry.md §Frames): the local "up" axis v is -Z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
from scipy.interpolate import BSpline, PPoly, make_interp_spline

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ParameterError
from schonflies_env.robot.params import param

DEGREE = 5
"""q of Eq. 17: quintic B-splines, C^4 overall (Section 5)."""

PAPER_K1 = 0.31
"""Table II, first row ("k1 = 0.31")."""
PAPER_K2 = 0.12
"""Table II, second row: printed "k1 = 0.12", read as k2 (docs/paper.md, slip 7)."""

MAX_PHASE = 600.0
"""chosen: motion and dwell times up to 10 min each (the reference table is sampled at L:
longer is a unit slip that would fill memory)."""

_ZERO_END = [(1, [0.0, 0.0]), (2, [0.0, 0.0]), (3, [0.0, 0.0])]


@dataclass(frozen=True)
class TrajectoryConfig:
    """The environment's default pick-and-place reference, every number with its provenance.

    Timeline: rest at P1 for ``dwell_start``, move for ``motion_time`` (= T of Eq. 23), rest at
    P5 for ``dwell_end``.  Local frame: origin at the pick point P1, u along base +X, v "up"
    (= base -Z), at lateral offset ``y0``.  The tool turns about its y axis from ``psi_start``
    to ``psi_end`` with the horizontal law s_u (Schönflies motion: it turns during the transfer).
    """

    motion_time: float = param(
        3.0,
        "chosen: T = 3.0 s so that with 0.25 s dwells the episode lasts 3.5 s and the paper's "
        "fault at T_f = 1.5 s (Section 7) hits mid-motion (tau = 0.42)",
        "s",
    )
    dwell_start: float = param(
        0.25, "chosen: 0.25 s at rest at P1 before the motion (settling, FDI threshold)", "s"
    )
    dwell_end: float = param(0.25, "chosen: 0.25 s at rest at P5 after the motion", "s")
    width: float = param(
        0.25,
        "chosen: w of Eq. 23; x spans [-0.125, 0.125] m, inside |x| <= 0.15 m "
        "(docs/geometry.md §Workspace)",
        "m",
    )
    height: float = param(
        0.05,
        "chosen: h of Eq. 23 (apex lift at P3); z spans [0.73, 0.78] m, inside 0.7-0.8 m "
        "(docs/geometry.md §Workspace)",
        "m",
    )
    x0: float = param(-0.125, "chosen: pick point P1, base X (centres the transfer on x = 0)", "m")
    y0: float = param(0.0, "chosen: pick point P1, base Y (plane of the transfer)", "m")
    z0: float = param(0.78, "chosen: pick point P1, base Z (down); the place point P5 is level",
                      "m")
    psi_start: float = param(
        0.75,
        "chosen: psi at P1; tilted, non-singular side "
        "(docs/geometry.md §Singularity: psi = 0 is singular)",
        "rad",
    )
    psi_end: float = param(
        1.05, "chosen: psi at P5; a 0.3 rad (17 deg) turn centred on HOME_POSE's 0.9 rad", "rad"
    )
    k1: float = param(PAPER_K1, "Table II: k1 = t8/t9 (Eq. 20)", "")
    k2: float = param(PAPER_K2,
                      "Table II (printed 'k1' twice; the second is k2 = t7/t8, Eq. 20)", "")
    via_u: tuple = param(
        (0.0, 0.02, 0.5, 0.98, 1.0),
        "chosen (Fig. 3 is not in the text): normalised u of P1..P5 of a door-shaped path; "
        "P2/P4 5 mm across from pick/place: near-vertical lift-off and set-down",
        "",
    )
    via_v: tuple = param(
        (0.0, 0.2, 1.0, 0.2, 0.0),
        "chosen: normalised v of P1..P5; P3 is the apex (0 <= v <= h along the path). Of the "
        "door-shaped sets tried, one for which Table II's (k1, k2) lies on the Eq. 25 front "
        "(docs/trajectory.md, sensitivity)",
        "",
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            name = f"TrajectoryConfig.{f.name}"
            if f.name in ("via_u", "via_v"):
                if not isinstance(v, (tuple, list)) or len(v) != 5:
                    raise ParameterError(f"{name} must hold the f = 5 via points P1..P5, "
                                         f"got {v!r}")
                v = tuple(V.real(x, f"{name}[{i}]") for i, x in enumerate(v))
            else:
                v = V.real(v, name)
            object.__setattr__(self, f.name, v)
        V.real(self.motion_time, "TrajectoryConfig.motion_time", lo=0.0, lo_open=True,
               hi=MAX_PHASE)
        V.real(self.dwell_start, "TrajectoryConfig.dwell_start", lo=0.0, hi=MAX_PHASE)
        V.real(self.dwell_end, "TrajectoryConfig.dwell_end", lo=0.0, hi=MAX_PHASE)
        for name in ("k1", "k2"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ParameterError(
                    f"{name} must lie in (0, 1) (Eq. 25), got {getattr(self, name)}"
                )
        if len(self.via_u) != 5 or len(self.via_v) != 5:
            raise ParameterError("via_u and via_v must hold the f = 5 via points P1..P5")

    @property
    def duration(self) -> float:
        """Total episode duration: dwell_start + motion_time + dwell_end (s)."""
        return self.dwell_start + self.motion_time + self.dwell_end


# --------------------------------------------------------------------------- normalised profile


def knot_vector(k1: float, k2: float) -> np.ndarray:
    """The 17 knots of Eq. 19 in the symmetric layout built from the ratios of Eq. 20.

    t9 = 1/2, t8 = k1 t9, t7 = k2 t8, t10 = 1 - t8, t11 = 1 - t7.
    """
    if not (0.0 < k1 < 1.0 and 0.0 < k2 < 1.0):
        raise ParameterError(f"k1, k2 must lie in (0, 1) (Eq. 25), got ({k1}, {k2})")
    t9 = 0.5
    t8 = k1 * t9
    t7 = k2 * t8
    return np.r_[np.zeros(DEGREE + 1), t7, t8, t9, 1.0 - t8, 1.0 - t7, np.ones(DEGREE + 1)]


def via_times(k1: float, k2: float) -> np.ndarray:
    """Normalised times of the via points P1..P5: the knots 0, t8, t9, t10, 1 (Eq. 19)."""
    t = knot_vector(k1, k2)
    return np.array([0.0, t[7], t[8], t[9], 1.0])


@lru_cache(maxsize=4096)
def motion_profile(
    k1: float = PAPER_K1,
    k2: float = PAPER_K2,
    via_u: tuple = TrajectoryConfig.via_u,
    via_v: tuple = TrajectoryConfig.via_v,
) -> BSpline:
    """The normalised profiles ``[s_u, s_v](tau)`` of Eq. 17 as one 2-vector quintic B-spline.

    The control points Q (11 x 2) solve the 11 linear conditions: interpolation of the five
    via points at tau = 0, t8, t9, t10, 1 and s' = s'' = s''' = 0 at tau = 0 and 1
    (scipy's ``make_interp_spline`` assembles and solves that collocation system).
    """
    y = np.column_stack([np.asarray(via_u, float), np.asarray(via_v, float)])
    return make_interp_spline(
        via_times(k1, k2), y, k=DEGREE, t=knot_vector(k1, k2), bc_type=(_ZERO_END, _ZERO_END)
    )


def derivative_control_points(
    knots: np.ndarray, Q: np.ndarray, r: int, q: int = DEGREE
) -> np.ndarray:
    """Control points Q_{i,r} of the r-th derivative by the recursion of Eq. 22.

    Q_{i,r} = (q - r + 1) / (t_{i+q+1} - t_{i+r}) (Q_{i+1,r-1} - Q_{i,r-1})   (0-based i here).
    The result has n - r rows and, with knots t[r : m - r], defines a degree q - r B-spline
    (Eq. 21).
    """
    if not 0 <= r <= q:
        raise ValueError(f"derivative order r must be in [0, {q}], got {r}")
    Qr = np.asarray(Q, float)
    for rr in range(1, r + 1):
        n = Qr.shape[0]
        i = np.arange(n - 1)
        den = knots[i + q + 1] - knots[i + rr]
        scale = np.where(den > 0.0, (q - rr + 1) / np.where(den > 0.0, den, 1.0), 0.0)
        Qr = scale.reshape(-1, *([1] * (Qr.ndim - 1))) * (Qr[1:] - Qr[:-1])
    return Qr


def profile_derivative(spline: BSpline, r: int) -> BSpline:
    """The r-th derivative of a profile as a B-spline built from Eqs. 21-22."""
    t, c, q = spline.t, spline.c, spline.k
    m = t.size
    Qr = derivative_control_points(t, c, r, q)
    return BSpline(t[r : m - r], Qr, q - r)


@lru_cache(maxsize=4096)
def _profile_derivatives_cached(k1: float, k2: float, via_u: tuple, via_v: tuple) -> tuple:
    s = motion_profile(k1, k2, via_u, via_v)
    return tuple([s] + [profile_derivative(s, r) for r in range(1, DEGREE + 1)])


def profile_derivatives(
    tau: np.ndarray,
    order: int = 3,
    k1: float = PAPER_K1,
    k2: float = PAPER_K2,
    via_u: tuple = TrajectoryConfig.via_u,
    via_v: tuple = TrajectoryConfig.via_v,
) -> np.ndarray:
    """[s, s', ..., s^(order)] of [s_u, s_v] at normalised times tau in [0, 1] (Eqs. 17, 21, 22).

    :returns: array (order + 1, len(tau), 2).  Derivatives are with respect to tau.
    """
    tau = np.clip(np.asarray(tau, float), 0.0, 1.0)
    sp = _profile_derivatives_cached(k1, k2, tuple(via_u), tuple(via_v))
    out = np.empty((order + 1, *tau.shape, 2))
    for r in range(order + 1):
        out[r] = sp[r](tau)  # tau = 1 is evaluated on the last span (left limit)
    return out


# --------------------------------------------------------------------------- exact peaks (Eq. 24)


def _piecewise(spline: BSpline, r: int) -> list[PPoly]:
    """Per component, the r-th derivative of the profile as a piecewise polynomial."""
    d = profile_derivative(spline, r)
    return [PPoly.from_spline(BSpline(d.t, d.c[:, j], d.k, extrapolate=False)) for j in range(2)]


def _norm_peak(pieces: list[PPoly], weights: tuple[float, float]) -> tuple[float, float]:
    """max over [0, 1] of sqrt(sum_j (w_j p_j(tau))^2) and its argmax, exactly.

    On each knot span the components are polynomials; the squared norm is a polynomial whose
    stationary points are the real roots of its derivative in the span.  The maximum is the
    largest value over those roots and the span's end points.
    """
    x = pieces[0].x
    best, arg = -1.0, 0.0
    for i in range(x.size - 1):
        dx = x[i + 1] - x[i]
        if dx <= 0.0:
            continue
        sq = np.polynomial.Polynomial([0.0])
        for pp, wj in zip(pieces, weights, strict=True):
            p = np.polynomial.Polynomial(pp.c[::-1, i] * wj)  # local power basis in (tau - x_i)
            sq = sq + p * p
        cand = [0.0, dx]
        if sq.degree() >= 1:
            rts = sq.deriv().roots()
            rts = rts[np.abs(rts.imag) <= 1e-9 * max(1.0, dx)].real
            cand.extend(rts[(rts > 0.0) & (rts < dx)].tolist())
        vals = sq(np.asarray(cand))
        k = int(np.argmax(vals))
        if vals[k] > best:
            best, arg = float(vals[k]), float(x[i] + cand[k])
    return math.sqrt(max(best, 0.0)), arg


def peak_acc_jerk(
    k1: float,
    k2: float,
    width: float = TrajectoryConfig.width,
    height: float = TrajectoryConfig.height,
    motion_time: float = TrajectoryConfig.motion_time,
    via_u: tuple = TrajectoryConfig.via_u,
    via_v: tuple = TrajectoryConfig.via_v,
) -> tuple[float, float]:
    """(a_max, j_max) of Eq. 24 for the physical path r(t) = [w s_u, h s_v] (Eq. 23), exact.

    a = [w s_u'', h s_v''] / T^2 and j = [w s_u''', h s_v'''] / T^3; the maxima of their norms
    over the motion are found from the polynomial pieces (see :func:`_norm_peak`), not from a
    sample grid.  Units: m/s^2 and m/s^3.
    """
    s = motion_profile(k1, k2, tuple(via_u), tuple(via_v))
    a, _ = _norm_peak(_piecewise(s, 2), (width, height))
    j, _ = _norm_peak(_piecewise(s, 3), (width, height))
    return a / motion_time**2, j / motion_time**3


def config_peaks(config: TrajectoryConfig) -> tuple[float, float]:
    """(a_max, j_max) of Eq. 24 for a configuration's path (m/s^2, m/s^3)."""
    return peak_acc_jerk(
        config.k1,
        config.k2,
        config.width,
        config.height,
        config.motion_time,
        config.via_u,
        config.via_v,
    )


# --------------------------------------------------------------------------- task space


def task_derivatives(config: TrajectoryConfig, t: np.ndarray, order: int = 2) -> np.ndarray:
    """Pose X = [x, y, z, psi] and its time derivatives to ``order`` at times t (s).

    Eq. 23 with tau = (t - dwell_start) / T, placed in the base frame:
    x = x0 + w s_u, y = y0, z = z0 - h s_v (v is up, Z is down), psi = psi0 + (psi1 - psi0) s_u.
    Outside the motion the pose rests at P1 / P5 and every derivative is zero.

    :returns: array (order + 1, len(t), 4).
    """
    t = np.atleast_1d(np.asarray(t, float))
    T = config.motion_time
    tau_raw = (t - config.dwell_start) / T
    moving = (tau_raw > 0.0) & (tau_raw < 1.0)
    s = profile_derivatives(tau_raw, order, config.k1, config.k2, config.via_u, config.via_v)
    dpsi = config.psi_end - config.psi_start
    out = np.zeros((order + 1, t.size, 4))
    for r in range(order + 1):
        scale = T ** (-r)
        su, sv = s[r, :, 0] * scale, s[r, :, 1] * scale
        if r > 0:
            su, sv = np.where(moving, su, 0.0), np.where(moving, sv, 0.0)
        out[r, :, 0] = config.width * su
        out[r, :, 2] = -config.height * sv
        out[r, :, 3] = dpsi * su
    out[0, :, 0] += config.x0
    out[0, :, 1] += config.y0
    out[0, :, 2] += config.z0
    out[0, :, 3] += config.psi_start
    return out


def task_reference(
    config: TrajectoryConfig, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, Xd, Xdd), each (len(t), 4), of the reference at times t (s); rests outside the motion."""
    d = task_derivatives(config, t, 2)
    return d[0], d[1], d[2]


# --------------------------------------------------------------------------- joint space


def joint_reference(
    params, config: TrajectoryConfig, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Theta_d, Theta_dot_d, Theta_ddot_d), each (len(t), 4), by the model's own kinematics.

    Theta_d = IK(X) (Eq. 3), Theta_dot_d = J^-1 Xd (Eq. 7), Theta_ddot_d = J^-1 (Xdd - Jdot
    Theta_dot_d) (derivative of Eq. 7) -- exact, no finite differences.

    :param params: a :class:`~schonflies_env.robot.params.RobotParams`.
    :raises UnreachablePoseError: if the path leaves the workspace.
    """
    X, Xd, Xdd = task_reference(config, t)
    theta = kin.inverse_kinematics(params, X)
    theta_dot = kin.joint_velocity(params, X, Xd)
    jdtd = dyn.jdot_thetadot(params, X, Xd)
    theta_ddot = kin.joint_velocity(params, X, Xdd - jdtd)
    return theta, theta_dot, theta_ddot


@lru_cache(maxsize=32)
def _reference_table(params, config: TrajectoryConfig, sample_time: float) -> dict:
    if not (math.isfinite(sample_time) and sample_time > 0.0):
        raise ParameterError(f"sample_time must be > 0, got {sample_time}")
    n = int(round(config.duration / sample_time))
    t = np.arange(n + 1) * sample_time
    X, Xd, Xdd = task_reference(config, t)
    th, thd, thdd = joint_reference(params, config, t)
    out = dict(t=t, theta_d=th, theta_dot_d=thd, theta_ddot_d=thdd, X=X, Xd=Xd, Xdd=Xdd)
    for a in out.values():
        a.setflags(write=False)
    return out


def reference_table(params, config: TrajectoryConfig, sample_time: float) -> dict:
    """The reference sampled at t_k = k sample_time, k = 0..round(duration / sample_time).

    Keys: t (K,), theta_d, theta_dot_d, theta_ddot_d, X, Xd, Xdd (K, 4).  Cached per
    (params, config, sample_time); the arrays are read-only and shared, the dict is a copy.
    """
    return dict(_reference_table(params, config, float(sample_time)))
