"""The two-objective choice of the time ratios (k1, k2) of Section 5 (Eqs. 24-25), and its CLI.

    minimise  f1 = a_max(k1, k2),  f2 = j_max(k1, k2)   over 0 < k1, k2 < 1          (Eq. 25)

for the *physical* path r(t) = [w s_u, h s_v] of the environment's default trajectory
(:class:`~schonflies_env.task.trajectory.TrajectoryConfig`: w, h, T and the via points).  The peaks
are exact (polynomial roots on every knot span,
:func:`~schonflies_env.task.trajectory.peak_acc_jerk`).

Optimiser: pymoo's NSGA-II (``pip install schonflies-ftc[pareto]``); without pymoo, a scipy
fallback (Chebyshev scalarisation, bounded Nelder-Mead from the best point of a grid, for a sweep
of weights).  Compromise rule: normalise both objectives by the front's ideal and nadir points and
take the front point nearest the ideal point (Euclidean).  The paper's (0.31, 0.12) is evaluated on
the same axes and located against the front by the multiplicative epsilon indicator
``eps = min_front max(a_f / a_p, j_f / j_p)``: eps < 1 means some front point lowers *both* peaks
by at least (1 - eps).

Usage::

    python -m baselines.pareto --out results/trajectory
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from schonflies_env.task.trajectory import (
    PAPER_K1,
    PAPER_K2,
    TrajectoryConfig,
    peak_acc_jerk,
    profile_derivatives,
    via_times,
)

K_BOUNDS = (0.01, 0.99)
"""chosen: search box for k1, k2 inside the open interval (0, 1) of Eq. 25; at the edges two knots
coalesce and the peaks grow without bound (they are ~10^2-10^4 times the interior values at 0.01
and 0.99), so nothing is lost by staying 0.01 inside."""

ON_FRONT_TOL = 0.01
"""Classification: 'on' the front if eps >= 1 - 1 %, 'near' if eps >= 1 - 10 %, else 'off'."""
NEAR_FRONT_TOL = 0.10


DEFAULT_CONFIG = TrajectoryConfig()
"""The environment's default trajectory, whose physical path the objectives are for."""


def objectives(k: np.ndarray, config: TrajectoryConfig = DEFAULT_CONFIG) -> np.ndarray:
    """[a_max, j_max] (m/s^2, m/s^3) of Eq. 24 for rows k = [k1, k2] of an (N, 2) array."""
    k = np.atleast_2d(np.asarray(k, float))
    out = np.empty((k.shape[0], 2))
    for i, (k1, k2) in enumerate(k):
        out[i] = peak_acc_jerk(
            float(k1), float(k2), config.width, config.height, config.motion_time,
            config.via_u, config.via_v,
        )
    return out


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Boolean mask of the rows of F (N, 2) that no other row dominates (minimisation).

    Two objectives: sort by (f1, f2) and keep a row when its f2 is below every f2 before it
    (O(N log N)); of exact duplicates only the first is kept.
    """
    F = np.asarray(F, float)
    order = np.lexsort((F[:, 1], F[:, 0]))
    f2 = F[order, 1]
    best_before = np.r_[np.inf, np.minimum.accumulate(f2)[:-1]]
    mask = np.zeros(len(F), dtype=bool)
    mask[order[f2 < best_before]] = True
    return mask


@dataclass
class ParetoResult:
    """The front (sorted by a_max), the compromise point and the paper point's location."""

    X: np.ndarray  # (N, 2) k1, k2 on the front
    F: np.ndarray  # (N, 2) a_max, j_max
    compromise: int
    paper_k: tuple[float, float]
    paper_F: np.ndarray
    backend: str
    evaluations: int
    seconds: float
    from_extra: int = 0

    @property
    def ideal(self) -> np.ndarray:
        return self.F.min(axis=0)

    @property
    def nadir(self) -> np.ndarray:
        return self.F.max(axis=0)

    def normalise(self, F: np.ndarray) -> np.ndarray:
        span = np.where(self.nadir > self.ideal, self.nadir - self.ideal, 1.0)
        return (np.asarray(F, float) - self.ideal) / span

    def paper_location(self) -> dict:
        """Where (0.31, 0.12) lies: epsilon indicator, dominance, normalised distance, class."""
        ratios = np.max(self.F / self.paper_F, axis=1)
        i_eps = int(np.argmin(ratios))
        eps = float(ratios[i_eps])
        dominated_by = np.all(self.F <= self.paper_F, axis=1) & np.any(
            self.F < self.paper_F, axis=1
        )
        # normalised distance to the piecewise-linear front
        P = self.normalise(self.F)
        p = self.normalise(self.paper_F)
        dist = float(np.min(np.linalg.norm(P - p, axis=1)))
        for a, b in zip(P[:-1], P[1:], strict=True):
            ab = b - a
            s = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
            dist = min(dist, float(np.linalg.norm(a + s * ab - p)))
        # front values at the paper's a_max and at its j_max (linear interpolation)
        a_f, j_f = self.F[:, 0], self.F[:, 1]
        j_at_a = float(np.interp(self.paper_F[0], a_f, j_f)) if a_f[0] <= self.paper_F[0] else None
        order = np.argsort(j_f)
        a_at_j = (
            float(np.interp(self.paper_F[1], j_f[order], a_f[order]))
            if j_f.min() <= self.paper_F[1]
            else None
        )
        if eps >= 1.0 - ON_FRONT_TOL:
            where = "on"
        elif eps >= 1.0 - NEAR_FRONT_TOL:
            where = "near"
        else:
            where = "off"
        return dict(
            where=where,
            eps=eps,
            both_reducible_by=max(0.0, 1.0 - eps),
            eps_point_k=self.X[i_eps].tolist(),
            eps_point_F=self.F[i_eps].tolist(),
            dominated=bool(np.any(dominated_by)),
            normalised_distance=dist,
            front_j_at_paper_a=j_at_a,
            front_a_at_paper_j=a_at_j,
        )


def _pymoo_front(config, pop_size, n_gen, seed, progress):
    try:
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.callback import Callback
        from pymoo.core.problem import Problem
        from pymoo.optimize import minimize
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "pymoo is not installed: `pip install schonflies-ftc[pareto]`, or use --backend scipy"
        ) from exc
    from tqdm import tqdm

    archive_x: list[np.ndarray] = []
    archive_f: list[np.ndarray] = []

    class _Problem(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=2, n_obj=2, xl=K_BOUNDS[0], xu=K_BOUNDS[1])

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = objectives(x, config)
            archive_x.append(np.array(x, float))
            archive_f.append(out["F"].copy())

    bar = tqdm(total=n_gen, desc="NSGA-II (Eq. 25)", unit="gen", disable=not progress)

    class _Progress(Callback):
        def notify(self, algorithm) -> None:
            bar.update(1)
            bar.set_postfix(evals=algorithm.evaluator.n_eval, front=len(algorithm.opt))

    res = minimize(
        _Problem(),
        NSGA2(pop_size=pop_size),
        ("n_gen", n_gen),
        seed=seed,
        callback=_Progress(),
        verbose=False,
    )
    bar.close()
    # every evaluated point, not only the last population: the front is their non-dominated set
    return np.vstack(archive_x), np.vstack(archive_f), int(res.algorithm.evaluator.n_eval)


def _scipy_front(config, n_weights, progress, grid=21):
    from scipy.optimize import minimize
    from tqdm import tqdm

    g = np.linspace(*K_BOUNDS, grid)
    G = np.array([(a, b) for a in g for b in g])
    FG = objectives(G, config)
    ideal, nadir = FG.min(axis=0), FG[non_dominated(FG)].max(axis=0)
    span = nadir - ideal
    n_eval = len(G)
    X, F = [G], [FG]
    for lam in tqdm(
        np.linspace(0.02, 0.98, n_weights), desc="Chebyshev sweep", disable=not progress
    ):
        wts = np.array([lam, 1.0 - lam])

        def cheb(k, wts=wts):
            f = (objectives(k, config)[0] - ideal) / span
            return float(np.max(wts * f) + 1e-3 * np.sum(wts * f))

        start = G[np.argmin([cheb(k) for k in G[:: max(1, len(G) // 100)]]) * max(1, len(G) // 100)]
        r = minimize(cheb, start, method="Nelder-Mead", bounds=[K_BOUNDS, K_BOUNDS],
                     options=dict(xatol=1e-6, fatol=1e-9, maxiter=400))
        n_eval += r.nfev
        X.append(r.x[None, :])
        F.append(objectives(r.x, config))
    X, F = np.vstack(X), np.vstack(F)
    return X, F, n_eval


def pareto_front(
    config: TrajectoryConfig = DEFAULT_CONFIG,
    backend: str = "pymoo",
    pop_size: int = 60,
    n_gen: int = 80,
    seed: int = 1,
    progress: bool = True,
    extra: tuple[np.ndarray, np.ndarray] | None = None,
) -> ParetoResult:
    """Approximate the Pareto front of Eq. 25 for ``config``'s physical path.

    The front is the non-dominated set of every point the optimiser evaluated, plus ``extra``
    (k, F) candidates (e.g. a grid) when given; ``from_extra`` counts front points that came
    from ``extra`` -- a check on the optimiser's convergence.

    :param backend: "pymoo" (NSGA-II, ``pop_size`` x ``n_gen``) or "scipy" (fallback).
    """
    t0 = time.perf_counter()
    if backend == "pymoo":
        X, F, n_eval = _pymoo_front(config, pop_size, n_gen, seed, progress)
    elif backend == "scipy":
        X, F, n_eval = _scipy_front(config, max(8, pop_size // 2), progress)
    else:
        raise ValueError(f"backend must be 'pymoo' or 'scipy', got {backend!r}")
    src = np.zeros(len(F), dtype=bool)
    if extra is not None:
        X = np.vstack([X, extra[0]])
        F = np.vstack([F, extra[1]])
        src = np.r_[src, np.ones(len(extra[1]), dtype=bool)]
    mask = non_dominated(F)
    X, F, src = X[mask], F[mask], src[mask]
    order = np.argsort(F[:, 0])
    X, F, src = X[order], F[order], src[order]
    paper_F = objectives([PAPER_K1, PAPER_K2], config)[0]
    res = ParetoResult(X, F, 0, (PAPER_K1, PAPER_K2), paper_F, backend, n_eval, 0.0)
    res.from_extra = int(src.sum())
    res.compromise = int(np.argmin(np.linalg.norm(res.normalise(F), axis=1)))
    res.seconds = time.perf_counter() - t0
    return res


# --------------------------------------------------------------------------- outputs


def _path_stats(config: TrajectoryConfig, k1: float, k2: float) -> dict:
    tau = np.linspace(0.0, 1.0, 4001)
    d = profile_derivatives(tau, 1, k1, k2, config.via_u, config.via_v)
    return dict(
        v_max_over_h=float(d[0, :, 1].max()),
        v_min_over_h=float(d[0, :, 1].min()),
        u_monotone=bool(np.all(d[1, :, 0] >= -1e-12)),
    )


def plot_pareto(res: ParetoResult, path: Path, cloud: np.ndarray | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if cloud is not None:
        ax.scatter(cloud[:, 0], cloud[:, 1], s=4, c="0.8", label="grid of (k1, k2) (context)")
    ax.plot(res.F[:, 0], res.F[:, 1], "o-", ms=3, lw=1, label=f"Pareto front ({res.backend})")
    c = res.F[res.compromise]
    kc = res.X[res.compromise]
    ax.plot(*c, "s", ms=9, mfc="none", mew=2, color="C2",
            label=f"compromise k=({kc[0]:.3f}, {kc[1]:.3f})")
    ax.plot(*res.paper_F, "*", ms=14, color="C3", label="paper (0.31, 0.12), Table II")
    ax.set_xscale("log")
    ax.set_yscale("log")
    lo = np.minimum(res.F.min(axis=0), res.paper_F) / 1.5
    hi = np.maximum(res.F.max(axis=0), res.paper_F) * 3.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel(r"$a_{max}$ (m/s$^2$)")
    ax.set_ylabel(r"$j_{max}$ (m/s$^3$)")
    ax.set_title("Eq. 25: peak acceleration vs peak jerk of the default path")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_profiles(config: TrajectoryConfig, ks: dict, path: Path) -> None:
    """Position, velocity, acceleration and jerk of u(t), v(t) for each (k1, k2) in ks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    T = config.motion_time
    tau = np.linspace(0.0, 1.0, 1501)
    fig, axes = plt.subplots(4, 2, figsize=(9, 9), sharex=True)
    names = ["position (m)", "velocity (m/s)", "acceleration (m/s$^2$)", "jerk (m/s$^3$)"]
    for j, (label, (k1, k2)) in enumerate(ks.items()):
        d = profile_derivatives(tau, 3, k1, k2, config.via_u, config.via_v)
        times = tau * T
        for r in range(4):
            for c, (scale, axis) in enumerate(((config.width, "u"), (config.height, "v"))):
                ax = axes[r, c]
                ax.plot(times, scale * d[r, :, c] / T**r, color=f"C{j}", label=label)
                if r == 0:
                    ax.set_title(f"{axis}(t) = {'w' if c == 0 else 'h'} s_{axis}(t/T)")
                    tv = via_times(k1, k2) * T
                    via = np.asarray(config.via_u if c == 0 else config.via_v) * scale
                    ax.plot(tv, via, "o", color=f"C{j}", ms=4)
                ax.set_ylabel(f"{axis}: {names[r]}", fontsize=8)
                ax.grid(True, alpha=0.3)
    for c in range(2):
        axes[-1, c].set_xlabel("t - dwell (s)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Eqs. 21-23: w = {config.width} m, h = {config.height} m, T = {T} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_path(config: TrajectoryConfig, ks: dict, path: Path) -> None:
    """The geometric path in the local frame (u, v) with the via points, for each (k1, k2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tau = np.linspace(0.0, 1.0, 1501)
    fig, ax = plt.subplots(figsize=(8, 2.6))
    for j, (label, (k1, k2)) in enumerate(ks.items()):
        d = profile_derivatives(tau, 0, k1, k2, config.via_u, config.via_v)[0]
        ax.plot(config.width * d[:, 0], config.height * d[:, 1], color=f"C{j}", label=label)
    ax.plot(config.width * np.array(config.via_u), config.height * np.array(config.via_v),
            "ko", ms=5, label="via points P1..P5")
    ax.set_xlabel("u (m), along base +X")
    ax.set_ylabel("v (m), up = base -Z")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_joint_reference(params, config: TrajectoryConfig, path: Path) -> float:
    """Theta_d, Theta_dot_d, Theta_ddot_d and the conditioning along the default trajectory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from schonflies_env.robot import kinematics as kin
    from schonflies_env.task.trajectory import joint_reference, task_reference

    t = np.linspace(0.0, config.duration, 1401)
    th, thd, thdd = joint_reference(params, config, t)
    X, _, _ = task_reference(config, t)
    cond = kin.conditioning(params, X)
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    for ax, y, lab in zip(axes[:3], (th, thd, thdd),
                          (r"$\Theta_d$ (rad)", r"$\dot\Theta_d$ (rad/s)",
                           r"$\ddot\Theta_d$ (rad/s$^2$)"), strict=True):
        for i in range(4):
            ax.plot(t, y[:, i], label=rf"$\theta_{i + 1}$")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    axes[3].plot(t, cond, "k")
    axes[3].set_ylabel("cond(J_X diag(1,1,1,1/l4))")
    axes[3].set_xlabel("t (s)")
    axes[3].grid(True, alpha=0.3)
    for ax in axes:
        ax.axvline(1.5, color="C3", lw=0.8, ls="--")
    fig.suptitle("Default reference in joint space (IK, J^-1, Jdot); dashed: T_f = 1.5 s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return float(cond.max())


def _fmt(x: float | None, n: int = 4) -> str:
    return "-" if x is None else f"{x:.{n}g}"


def write_tables(res: ParetoResult, config: TrajectoryConfig, out: Path, extra: dict) -> dict:
    """pareto.csv (the front), pareto.json (the summary) and pareto.md; returns the summary."""
    write_front_csv(res, out / "pareto.csv")
    summary = summary_dict(res, config, extra)
    (out / "pareto.json").write_text(json.dumps(summary, indent=2))
    (out / "pareto.md").write_text("\n".join(markdown_lines(res, config, extra)) + "\n")
    return summary


def write_front_csv(res: ParetoResult, path: Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["k1", "k2", "a_max_m_s2", "j_max_m_s3", "compromise"])
        for i, (x, f) in enumerate(zip(res.X, res.F, strict=True)):
            w.writerow([f"{x[0]:.6f}", f"{x[1]:.6f}", f"{f[0]:.6g}", f"{f[1]:.6g}",
                        int(i == res.compromise)])


def summary_dict(res: ParetoResult, config: TrajectoryConfig, extra: dict) -> dict:
    loc = res.paper_location()
    kc, Fc = res.X[res.compromise], res.F[res.compromise]
    return dict(
        config={f.name: getattr(config, f.name) for f in dataclasses.fields(config)},
        backend=res.backend,
        evaluations=res.evaluations,
        optimiser_seconds=res.seconds,
        front_size=len(res.F),
        ideal=res.ideal.tolist(),
        nadir=res.nadir.tolist(),
        compromise=dict(k=kc.tolist(), F=Fc.tolist(), **_path_stats(config, *kc)),
        paper=dict(
            k=list(res.paper_k), F=res.paper_F.tolist(), **_path_stats(config, *res.paper_k), **loc
        ),
        **extra,
    )


def _point_row(name: str, k: tuple, F: np.ndarray, config: TrajectoryConfig, fmt: str) -> str:
    st = _path_stats(config, *k)
    return (f"| {name} | {k[0]:{fmt}} | {k[1]:{fmt}} | {F[0]:.4g} | {F[1]:.4g} | "
            f"{st['v_max_over_h']:.3f} | {st['u_monotone']} |")


def markdown_lines(res: ParetoResult, config: TrajectoryConfig, extra: dict) -> list[str]:
    loc = res.paper_location()
    lines = [
        "# Pareto front of Eq. 25 for the default path",
        "",
        f"Path: w = {config.width} m, h = {config.height} m, T = {config.motion_time} s, "
        f"via u = {config.via_u}, via v = {config.via_v}.  Backend: {res.backend}, "
        f"{res.evaluations} evaluations in {res.seconds:.1f} s; {len(res.F)} front points "
        f"({res.from_extra} of them from the grid of (k1, k2)).",
        "",
        "| point | k1 | k2 | a_max (m/s^2) | j_max (m/s^3) | max v / h | s_u monotone |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = [("min a_max end", 0), ("compromise (nearest ideal, normalised)", res.compromise),
            ("min j_max end", len(res.F) - 1)]
    lines += [_point_row(name, tuple(res.X[i]), res.F[i], config, ".4f") for name, i in rows]
    lines.append(_point_row("paper, Table II", tuple(res.paper_k), res.paper_F, config, ""))
    lines += [
        "",
        "## Where the paper's (0.31, 0.12) lies",
        "",
        f"- classification: **{loc['where']}** the front (on: eps >= {1 - ON_FRONT_TOL:g}, "
        f"near: eps >= {1 - NEAR_FRONT_TOL:g})",
        f"- epsilon indicator eps = min_front max(a/a_p, j/j_p) = {loc['eps']:.4f}: a front point "
        f"(k = {np.round(loc['eps_point_k'], 4).tolist()}) lowers both peaks by "
        f"{100 * loc['both_reducible_by']:.1f} % or more",
        f"- dominated by the front: {loc['dominated']}",
        f"- distance to the front in ideal-nadir normalised objectives: "
        f"{loc['normalised_distance']:.4f}",
        f"- front j_max at the paper's a_max: {_fmt(loc['front_j_at_paper_a'])} m/s^3 "
        f"(paper {res.paper_F[1]:.4g}); front a_max at the paper's j_max: "
        f"{_fmt(loc['front_a_at_paper_j'])} m/s^2 (paper {res.paper_F[0]:.4g})",
    ]
    if extra.get("sensitivity"):
        lines += [
            "",
            "## Sensitivity to the via points (Fig. 3 is not available)",
            "",
            "| via u | via v | compromise k | paper a_max, j_max | eps | paper is |",
            "|---|---|---|---|---|---|",
        ]
        for s in extra["sensitivity"]:
            lines.append(
                f"| {s['via_u']} | {s['via_v']} | ({s['k'][0]:.3f}, {s['k'][1]:.3f}) | "
                f"{s['paper_F'][0]:.4g}, {s['paper_F'][1]:.4g} | {s['eps']:.3f} | {s['where']} |"
            )
    if "timings" in extra:
        lines += ["", "## Timings", ""]
        lines += [f"- {k}: {v:.1f} s" for k, v in extra["timings"].items()]
    return lines


SENSITIVITY_VIA = (
    ((0.0, 0.02, 0.5, 0.98, 1.0), (0.0, 0.1, 1.0, 0.1, 0.0)),
    ((0.0, 0.02, 0.5, 0.98, 1.0), (0.0, 0.3, 1.0, 0.3, 0.0)),
    ((0.0, 0.05, 0.5, 0.95, 1.0), (0.0, 0.35, 1.0, 0.35, 0.0)),
    ((0.0, 0.05, 0.5, 0.95, 1.0), (0.0, 1.0, 1.0, 1.0, 0.0)),
    ((0.0, 0.15, 0.5, 0.85, 1.0), (0.0, 0.6, 1.0, 0.6, 0.0)),
)
"""chosen: alternative door-shaped via sets (lower / higher shoulders; wider shoulders; sharp
corners at full height) to show how much the verdict on (0.31, 0.12) depends on the unknown
Fig. 3."""


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/trajectory"))
    ap.add_argument("--backend", choices=("pymoo", "scipy"), default="pymoo")
    ap.add_argument("--pop", type=int, default=80, help="NSGA-II population")
    ap.add_argument("--gen", type=int, default=100, help="NSGA-II generations")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--grid", type=int, default=50, help="grid per axis, context and front check")
    ap.add_argument("--no-sensitivity", action="store_true", help="skip the via-point study")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)

    from tqdm import tqdm

    from schonflies_env import RobotParams

    t_all = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    config = TrajectoryConfig()
    progress = not args.quiet
    if args.backend == "pymoo":
        try:
            import pymoo  # noqa: F401
        except ImportError:
            print("pymoo is not installed (pip install schonflies-ftc[pareto]); using scipy.")
            args.backend = "scipy"
    timings: dict[str, float] = {}
    cloud = extra = None
    if args.grid > 0:
        t0 = time.perf_counter()
        g = np.linspace(*K_BOUNDS, args.grid)
        G = np.array([(a, b) for a in g for b in g])
        cloud = np.vstack([objectives(G[i : i + 64], config)
                           for i in tqdm(range(0, len(G), 64), desc="grid of (k1, k2)",
                                         disable=not progress)])
        extra = (G, cloud)
        timings["grid"] = time.perf_counter() - t0
    res = pareto_front(config, args.backend, args.pop, args.gen, args.seed, progress, extra)
    timings["front (optimiser)"] = res.seconds

    sensitivity = []
    if not args.no_sensitivity:
        t0 = time.perf_counter()
        for vu, vv in tqdm(SENSITIVITY_VIA, desc="via-point sensitivity", disable=not progress):
            cfg = dataclasses.replace(config, via_u=vu, via_v=vv)
            g = np.linspace(*K_BOUNDS, 21)
            G = np.array([(a, b) for a in g for b in g])
            r = pareto_front(cfg, args.backend, 40, 40, args.seed, False,
                             (G, objectives(G, cfg)))
            loc = r.paper_location()
            sensitivity.append(dict(via_u=vu, via_v=vv, k=r.X[r.compromise].tolist(),
                                    F=r.F[r.compromise].tolist(), paper_F=r.paper_F.tolist(),
                                    eps=loc["eps"], where=loc["where"]))
        timings["via-point sensitivity"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    kc = tuple(res.X[res.compromise])
    ks = {"paper (0.31, 0.12)": res.paper_k, f"compromise ({kc[0]:.3f}, {kc[1]:.3f})": kc}
    plot_pareto(res, args.out / "pareto.png", cloud)
    plot_profiles(config, ks, args.out / "profiles.png")
    plot_path(config, ks, args.out / "path.png")
    cond_max = plot_joint_reference(RobotParams(), config, args.out / "joint_reference.png")
    timings["figures"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    summary = write_tables(res, config, args.out, dict(
        sensitivity=sensitivity, timings=timings, default_cond_max=cond_max,
        front_points_from_grid=res.from_extra))
    loc = summary["paper"]
    print(
        f"front: {len(res.F)} points; compromise k = ({kc[0]:.4f}, {kc[1]:.4f}) "
        f"a_max = {res.F[res.compromise, 0]:.4g} m/s^2, "
        f"j_max = {res.F[res.compromise, 1]:.4g} m/s^3"
    )
    print(
        f"paper (0.31, 0.12): a_max = {res.paper_F[0]:.4g}, j_max = {res.paper_F[1]:.4g}; "
        f"{loc['where']} the front, eps = {loc['eps']:.4f} "
        f"(both peaks reducible by {100 * loc['both_reducible_by']:.1f} %)"
    )
    print(f"wrote {args.out}/pareto.png, profiles.png, path.png, joint_reference.png, "
          f"pareto.md, pareto.csv, pareto.json in {timings['total']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
