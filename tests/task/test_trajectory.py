"""Checks of the Section 5 reference (Eqs. 17-25) and its map to joint space."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.interpolate import PPoly

from schonflies_env import RobotParams
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.errors import ParameterError
from schonflies_env.robot.params import COND_LIMIT_WORKSPACE
from schonflies_env.task.trajectory import (
    DEGREE,
    TrajectoryConfig,
    config_peaks,
    joint_reference,
    knot_vector,
    motion_profile,
    peak_acc_jerk,
    profile_derivative,
    profile_derivatives,
    reference_table,
    task_derivatives,
    task_reference,
    via_times,
)

CFG = TrajectoryConfig()
PARAMS = RobotParams()
K_CASES = [(CFG.k1, CFG.k2), (0.5, 0.5), (0.15, 0.8), (0.8, 0.05)]


def _interior_knots(k1: float, k2: float) -> np.ndarray:
    return knot_vector(k1, k2)[DEGREE + 1 : -(DEGREE + 1)]


def test_knot_and_control_point_counts_match_section_5():
    t = knot_vector(CFG.k1, CFG.k2)
    s = motion_profile(CFG.k1, CFG.k2)
    f, q = 5, DEGREE
    assert t.size == 2 * (q + 1) + f  # m of Section 5
    assert s.c.shape == (q + f + 1, 2)  # n of Section 5, one column per axis u, v
    t7, t8, t9, t10, t11 = _interior_knots(CFG.k1, CFG.k2)
    assert t8 / t9 == pytest.approx(CFG.k1, rel=1e-14)  # Eq. 20
    assert t7 / t8 == pytest.approx(CFG.k2, rel=1e-14)
    assert t10 == pytest.approx(1 - t8) and t11 == pytest.approx(1 - t7)
    assert np.all(np.diff(t[DEGREE:-DEGREE]) > 0)


@pytest.mark.parametrize("k1,k2", K_CASES)
def test_via_points_are_hit(k1, k2):
    vals = profile_derivatives(via_times(k1, k2), 0, k1, k2)[0]
    np.testing.assert_allclose(vals[:, 0], CFG.via_u, atol=1e-12)
    np.testing.assert_allclose(vals[:, 1], CFG.via_v, atol=1e-12)


@pytest.mark.parametrize("k1,k2", K_CASES)
def test_rest_to_rest_velocity_acceleration_jerk_zero(k1, k2):
    d = profile_derivatives(np.array([0.0, 1.0]), 3, k1, k2)
    scale = np.abs(profile_derivatives(np.linspace(0, 1, 501), 3, k1, k2)).max()
    assert np.abs(d[1:]).max() <= 1e-11 * scale
    # and the derivatives are genuinely non-zero inside, so the check above is not vacuous
    assert np.abs(profile_derivatives(np.array([0.3]), 3, k1, k2)[1:]).min() > 1e-3


def _left_right(spline, r: int, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact left and right limits of the r-th derivative at the knots (from polynomial pieces)."""
    left, right = [], []
    for j in range(2):
        pp = PPoly.from_spline((spline.t, spline.c[:, j], spline.k)).derivative(r)
        x, c = pp.x, pp.c
        lj, rj = [], []
        for kn in knots:
            i_r = int(np.flatnonzero(np.isclose(x, kn, rtol=0, atol=0))[-1])  # span starting at kn
            i_l = i_r - 1
            dx = x[i_l + 1] - x[i_l]
            lj.append(np.polyval(c[:, i_l], dx))
            rj.append(np.polyval(c[:, i_r], 0.0))
        left.append(lj)
        right.append(rj)
    return np.array(left).T, np.array(right).T


@pytest.mark.parametrize("k1,k2", K_CASES)
def test_c4_at_interior_knots_and_fifth_derivative_jumps(k1, k2):
    s = motion_profile(k1, k2)
    knots = _interior_knots(k1, k2)
    for r in range(5):
        lo, hi = _left_right(s, r, knots)
        scale = max(1.0, np.abs(lo).max())
        np.testing.assert_allclose(lo, hi, rtol=0, atol=1e-9 * scale, err_msg=f"order {r}")
    lo, hi = _left_right(s, 5, knots)
    jump = np.linalg.norm(lo - hi, axis=1)
    # far above rounding (~1e-12 of the scale): C^4, not C^5, at every knot
    assert np.all(jump > 1e-6 * np.abs(lo).max()), jump


@pytest.mark.parametrize("k1,k2", K_CASES)
def test_eq22_derivatives_match_scipy(k1, k2):
    s = motion_profile(k1, k2)
    tau = np.linspace(0.0, 1.0, 1001)
    for r in range(1, DEGREE + 1):
        ours = profile_derivative(s, r)(tau)
        ref = s.derivative(r)(tau)
        assert np.abs(ours - ref).max() <= 1e-9 * max(1.0, np.abs(ref).max()), r


def test_profiles_symmetric_about_half_time():
    tau = np.linspace(0.0, 0.5, 301)
    d = profile_derivatives(tau, 3)
    m = profile_derivatives(1.0 - tau, 3)
    # s_u(1 - tau) = 1 - s_u(tau); s_v(1 - tau) = s_v(tau); derivatives with (-1)^r
    np.testing.assert_allclose(m[0, :, 0], 1.0 - d[0, :, 0], atol=1e-12)
    np.testing.assert_allclose(m[0, :, 1], d[0, :, 1], atol=1e-12)
    for r in range(1, 4):
        np.testing.assert_allclose(m[r, :, 0], (-1) ** (r + 1) * d[r, :, 0], atol=1e-9)
        np.testing.assert_allclose(m[r, :, 1], (-1) ** r * d[r, :, 1], atol=1e-9)
    # in physical time: about T/2 of the motion, x and psi are odd, z even, y constant
    tm = CFG.dwell_start + 0.5 * CFG.motion_time
    dt = np.linspace(0.0, 0.5 * CFG.duration, 201)
    Xp, Xm = task_derivatives(CFG, tm + dt, 2), task_derivatives(CFG, tm - dt, 2)
    mid = task_derivatives(CFG, np.array([tm]), 0)[0, 0]
    for r in range(3):
        odd = Xp[r] - (mid if r == 0 else 0.0)
        oddm = Xm[r] - (mid if r == 0 else 0.0)
        sgn = (-1) ** r
        np.testing.assert_allclose(oddm[:, [0, 3]], -sgn * odd[:, [0, 3]], atol=1e-12)
        np.testing.assert_allclose(oddm[:, 2], sgn * odd[:, 2], atol=1e-12)


def test_exact_peaks_bound_dense_sampling_and_scale_with_T():
    a, j = config_peaks(CFG)
    T = CFG.motion_time
    tau = np.linspace(0.0, 1.0, 200_001)
    d = profile_derivatives(tau, 3)
    w = np.array([CFG.width, CFG.height])
    a_s = np.linalg.norm(d[2] * w, axis=1).max() / T**2
    j_s = np.linalg.norm(d[3] * w, axis=1).max() / T**3
    assert a_s <= a * (1 + 1e-12) and j_s <= j * (1 + 1e-12)
    assert a - a_s <= 1e-7 * a and j - j_s <= 1e-7 * j
    a2, j2 = peak_acc_jerk(CFG.k1, CFG.k2, CFG.width, CFG.height, T / 2)
    assert a2 == pytest.approx(4 * a, rel=1e-12)
    assert j2 == pytest.approx(8 * j, rel=1e-12)
    # the objectives do depend on (k1, k2)
    assert abs(peak_acc_jerk(0.6, 0.3)[0] - a) > 1e-3 * a


def test_task_reference_rests_outside_motion_and_is_continuous():
    t = np.array([0.0, 0.1, CFG.dwell_start, CFG.dwell_start + CFG.motion_time, CFG.duration])
    X, Xd, Xdd = task_reference(CFG, t)
    np.testing.assert_allclose(X[0], [CFG.x0, CFG.y0, CFG.z0, CFG.psi_start], atol=1e-15)
    np.testing.assert_allclose(X[1], X[0], atol=1e-15)
    np.testing.assert_allclose(X[-1], [CFG.x0 + CFG.width, CFG.y0, CFG.z0, CFG.psi_end], atol=1e-12)
    assert np.abs(Xd).max() <= 1e-12 and np.abs(Xdd).max() <= 1e-10
    # first-order continuity at the start of the motion (jerk-free departure)
    eps = 1e-4
    _, Xd_e, Xdd_e = task_reference(CFG, np.array([CFG.dwell_start + eps]))
    assert np.abs(Xdd_e).max() < 1e-5  # ~ snap * eps^2 / 2


def _fd(f, t: np.ndarray, h: float, order: int) -> np.ndarray:
    """Fourth-order central differences of f at t (first or second derivative)."""
    fm2, fm1, f0, fp1, fp2 = (f(t + k * h) for k in (-2, -1, 0, 1, 2))
    if order == 1:
        return (fm2 - 8 * fm1 + 8 * fp1 - fp2) / (12 * h)
    return (-fm2 + 16 * fm1 - 30 * f0 + 16 * fp1 - fp2) / (12 * h**2)


def test_joint_reference_matches_finite_differences_of_ik():
    t = CFG.dwell_start + np.linspace(0.02, 0.98, 97) * CFG.motion_time
    th, thd, thdd = joint_reference(PARAMS, CFG, t)

    def ik(tt):
        return kin.inverse_kinematics(PARAMS, task_reference(CFG, tt)[0])

    np.testing.assert_allclose(th, ik(t), atol=0)
    fd1 = _fd(ik, t, 1e-3, 1)
    fd2 = _fd(ik, t, 1e-3, 2)
    assert np.abs(thd - fd1).max() <= 1e-6 * np.abs(thd).max()
    assert np.abs(thdd - fd2).max() <= 1e-6 * np.abs(thdd).max()


def test_default_trajectory_reachable_and_well_conditioned():
    tab = reference_table(PARAMS, CFG, 1e-3)
    cond = kin.conditioning(PARAMS, tab["X"])
    assert np.all(np.isfinite(tab["theta_d"]))
    assert cond.max() <= COND_LIMIT_WORKSPACE, cond.max()
    X = tab["X"]
    assert np.abs(X[:, 0]).max() <= 0.15 + 1e-12
    assert 0.7 <= X[:, 2].min() and X[:, 2].max() <= 0.8
    assert 0.7 <= X[:, 3].min() and X[:, 3].max() <= 1.2


def test_reference_table_layout_cache_and_read_only():
    dt = 2e-3
    tab = reference_table(PARAMS, CFG, dt)
    n = round(CFG.duration / dt)
    assert tab["t"].shape == (n + 1,) and tab["t"][-1] == pytest.approx(CFG.duration)
    np.testing.assert_allclose(tab["t"], np.arange(n + 1) * dt, rtol=0, atol=1e-15)
    for key in ("theta_d", "theta_dot_d", "theta_ddot_d", "X", "Xd", "Xdd"):
        assert tab[key].shape == (n + 1, 4)
        assert not tab[key].flags.writeable
    with pytest.raises(ValueError):
        tab["theta_d"][0, 0] = 1.0
    again = reference_table(PARAMS, CFG, dt)
    assert again["theta_d"] is tab["theta_d"]
    # the start is at rest and reachable: the environment starts the robot there
    assert np.abs(tab["theta_dot_d"][0]).max() == 0.0
    th, thd, _ = joint_reference(PARAMS, CFG, tab["t"][::50])
    np.testing.assert_allclose(tab["theta_d"][::50], th, atol=0)
    np.testing.assert_allclose(tab["theta_dot_d"][::50], thd, atol=0)


def test_config_validation_and_duration():
    assert CFG.duration == pytest.approx(CFG.dwell_start + CFG.motion_time + CFG.dwell_end)
    assert CFG.duration == pytest.approx(3.5)
    assert (CFG.k1, CFG.k2) == (0.31, 0.12)
    for bad in (dict(k1=1.0), dict(k2=0.0), dict(motion_time=0.0), dict(via_u=(0, 1))):
        with pytest.raises(ParameterError):
            dataclasses.replace(CFG, **bad)
    assert hash(CFG) == hash(TrajectoryConfig())


# --------------------------------------------------------------------------- Eq. 25 (tiny budget)


def test_non_dominated_matches_brute_force():
    from baselines.pareto import non_dominated

    rng = np.random.default_rng(0)
    F = rng.random((300, 2))
    F[:5] = F[5]  # duplicates: only one of them may survive
    brute = np.array([not np.any(np.all(F <= f, axis=1) & np.any(F < f, axis=1)) for f in F])
    mask = non_dominated(F)
    # the sweep keeps exactly one copy of a duplicated non-dominated point
    assert np.all(mask <= brute)
    assert {tuple(f) for f in F[mask]} == {tuple(f) for f in F[brute]}


def test_pareto_front_tiny_budget_is_consistent():
    from baselines.pareto import _scipy_front, non_dominated, objectives, pareto_front

    pytest.importorskip("pymoo")
    res = pareto_front(CFG, "pymoo", pop_size=12, n_gen=4, seed=0, progress=False)
    assert np.all(non_dominated(res.F))
    assert np.all(np.diff(res.F[:, 0]) > 0) and np.all(np.diff(res.F[:, 1]) < 0)
    np.testing.assert_allclose(objectives(res.X, CFG), res.F, rtol=1e-12)
    np.testing.assert_allclose(res.paper_F, config_peaks(CFG), rtol=1e-12)
    assert 0 <= res.compromise < len(res.F)
    loc = res.paper_location()
    if loc["eps"] < 1.0:
        assert loc["dominated"]
    if loc["dominated"]:
        assert loc["eps"] <= 1.0
    # with the paper point itself among the candidates, it can be beaten by at most eps <= 1
    res2 = pareto_front(
        CFG, "pymoo", 12, 4, 0, False, (np.array([[0.31, 0.12]]), res.paper_F[None])
    )
    assert res2.paper_location()["eps"] <= 1.0 + 1e-12
    X, F, n = _scipy_front(CFG, n_weights=2, progress=False, grid=5)
    assert n >= 25 and np.all(np.isfinite(F)) and np.all((X >= 0.01) & (X <= 0.99))
