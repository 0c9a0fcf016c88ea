"""Figures of the paper's comparison (equivalents of Figs. 5-12), from a rollout log.

Each function takes what it plots (arrays, labels) and a path; none runs a simulation.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402

from controllers import registry  # noqa: E402

DESIRED = "black"


def color(name: str) -> str:
    """A controller's colour (its registry entry); grey for anything else."""
    return registry.spec(name).color if name in registry.names() else "tab:gray"


def style(name: str):
    """A controller's line style (Jin's TDC dashed: it can coincide with ANFITSM-TDE)."""
    return registry.spec(name).line_style if name in registry.names() else "-"
JOINT_LABELS = [r"$\theta_1$", r"$\theta_2$", r"$\theta_3$", r"$\theta_4$"]
TASK_LABELS = ["x [m]", "y [m]", "z [m]", r"$\psi$ [rad]"]


# Fixed margins per figure shape (fractions of the figure), instead of tight_layout: its
# layout pass draws every tick label once more and was half of the figures' time.
GRID_2X2 = {"left": 0.07, "right": 0.99, "bottom": 0.08, "top": 0.91, "wspace": 0.2,
            "hspace": 0.08}
GRID_4X4 = {"left": 0.075, "right": 0.99, "bottom": 0.065, "top": 0.9, "wspace": 0.06,
            "hspace": 0.12}
SINGLE = {"left": 0.085, "right": 0.985, "bottom": 0.14, "top": 0.9}
ROW_OF_3 = {"left": 0.055, "right": 0.99, "bottom": 0.08, "top": 0.83, "wspace": 0.22}
DPI = 110


def _log_y(ax) -> None:
    """Log y axis with major ticks only: the minor ticks of a log axis are ~30 tick artists per
    panel and were most of the drawing time; the major grid still reads a decade."""
    ax.set_yscale("log")
    ax.yaxis.set_minor_locator(NullLocator())


def _finish(fig, path: Path, t_fault: float | None, axes, margins: dict) -> None:
    for ax in np.ravel(axes):
        if t_fault is not None and ax.name != "3d":
            ax.axvline(t_fault, color="0.5", ls=":", lw=1)
        ax.grid(alpha=0.3)
    fig.subplots_adjust(**margins)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _decimate(t: np.ndarray, y: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    return t[::step], y[::step]


def signals(
    path: Path,
    t: np.ndarray,
    curves: Mapping[str, np.ndarray],
    labels: Mapping[str, str],
    ylabels: Sequence[str],
    title: str,
    t_fault: float | None = None,
    desired: np.ndarray | None = None,
    log_abs: bool = False,
    hlines: Sequence[float] = (),
    step: int = 1,
) -> None:
    """Four panels (one per joint/coordinate/actuator), one line per controller.

    :param curves: name -> (K+1, 4).  ``log_abs`` plots |y| on a log axis.
    """
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for i, ax in enumerate(axes.ravel()):
        if desired is not None:
            tt, yy = _decimate(t, desired[:, i], step)
            ax.plot(tt, yy, color=DESIRED, lw=2.2, ls="--", label="desired")
        for name, y in curves.items():
            tt, yy = _decimate(t, y[:, i], step)
            if log_abs:
                yy = np.abs(yy)
            ax.plot(tt, yy, color=color(name), lw=0.9, ls=style(name),
                    label=labels[name])
        for h in hlines:
            ax.axhline(h, color="k", lw=0.8, ls="-.")
        if log_abs:
            _log_y(ax)
            ax.set_ylim(bottom=1e-6)
        ax.set_ylabel(ylabels[i])
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(title)
    _finish(fig, path, t_fault, axes, GRID_2X2)


def path_3d(path: Path, desired: np.ndarray, poses: Mapping[str, np.ndarray],
            labels: Mapping[str, str], title: str) -> None:
    """End-effector path (x, y, z) in 3-D (Fig. 9); Z points down, so the axis is inverted."""
    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(desired[:, 0], desired[:, 1], desired[:, 2], color="k", lw=2.5, ls="--",
            label="desired")
    for name, X in poses.items():
        ok = np.isfinite(X[:, 0])
        ax.plot(X[ok, 0], X[ok, 1], X[ok, 2], color=color(name), lw=1.0,
                ls=style(name), label=labels[name])
        if not ok.all() and ok.any():
            j = np.flatnonzero(ok)[-1]
            ax.scatter(X[j, 0], X[j, 1], X[j, 2], color=color(name), marker="x", s=60)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (down)")
    ax.invert_zaxis()
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.95)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def residuals(path: Path, t: np.ndarray, raw: np.ndarray | None, filt: np.ndarray,
              thresholds: np.ndarray, truth: np.ndarray | None, title: str,
              t_fault: float | None = None) -> None:
    """Residuals of Eq. 42 per actuator with thresholds (Fig. 11); truth = -Φ if given."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for i, ax in enumerate(axes.ravel()):
        if raw is not None:
            ax.plot(t, raw[:, i], color="0.75", lw=0.5, label="raw $R_{TDE}$")
        if truth is not None:
            ax.plot(t, truth[:, i], color="k", lw=1.0, ls="--", label=r"$-\Phi$ (truth)")
        ax.plot(t, filt[:, i], color="tab:red", lw=1.0, label="filtered")
        for s in (1, -1):
            ax.axhline(s * thresholds[i], color="tab:blue", lw=1.0, ls="-.",
                       label="threshold" if s == 1 else None)
        lim = max(4 * thresholds[i], np.nanmax(np.abs(filt[:, i])) * 1.15)
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"actuator {i + 1} [N m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8, loc="lower left")
    fig.suptitle(title)
    _finish(fig, path, t_fault, axes, GRID_2X2)


def isolation(path: Path, t: np.ndarray, filt: Sequence[np.ndarray], thresholds: np.ndarray,
              title: str, t_fault: float) -> None:
    """Grid: row j = Eq. 44 fault on actuator j only, column i = |residual i| / threshold."""
    fig, axes = plt.subplots(4, 4, figsize=(12, 8.5), sharex=True, sharey=True)
    for j in range(4):
        for i in range(4):
            ax = axes[j, i]
            ax.plot(t, np.abs(filt[j][:, i]) / thresholds[i], lw=0.8,
                    color="tab:red" if i == j else "tab:blue")
            ax.axhline(1.0, color="k", lw=0.8, ls="-.")
            _log_y(ax)
            ax.set_ylim(1e-2, 1e2)
            if j == 0:
                ax.set_title(f"residual {i + 1}", fontsize=9)
            if i == 0:
                ax.set_ylabel(f"fault on {j + 1}\n|r|/Z", fontsize=9)
            if j == 3:
                ax.set_xlabel("t [s]")
    fig.suptitle(title)
    _finish(fig, path, t_fault, axes, GRID_4X4)


def criteria_bars(path: Path, values: Mapping[str, Mapping[str, Sequence[float]]],
                  labels: Mapping[str, str], lost: Mapping[str, Sequence[float | None]],
                  groups: Sequence[str], title: str) -> list[tuple[str, str, int, str]]:
    """Bars of ITAE, ITASE, IASE (Fig. 12) per controller, one group per scenario.

    A lost run's integral stops at the loss and is not comparable with a finished run's: it
    gets no bar, only an outlined empty slot with the text "lost at t s" (never a height).

    :param values: criterion -> controller -> one value per group.
    :param lost: controller -> per group the loss time [s], ``None`` for a finished run.
    :returns: (criterion, controller, group index, text) of every lost slot drawn.
    """
    crits = list(values)
    names = list(next(iter(values.values())))
    fig, axes = plt.subplots(1, len(crits), figsize=(4.2 * len(crits), 4.2))
    width = 0.8 / len(names)
    x = np.arange(len(groups))
    drawn: list[tuple[str, str, int, str]] = []
    for ax, c in zip(np.atleast_1d(axes), crits, strict=True):
        finished = [v for n in names for v, t in zip(values[c][n], lost[n], strict=True)
                    if t is None and np.isfinite(v) and v > 0]
        low = min(finished) / 3 if finished else 1e-3
        for k, name in enumerate(names):
            v = np.asarray(values[c][name], dtype=float)
            shown = np.array([np.nan if t is not None else a
                              for a, t in zip(v, lost[name], strict=True)])
            pos = x + (k - (len(names) - 1) / 2) * width
            ax.bar(pos, shown, width, color=color(name), label=labels[name])
            for g, t in enumerate(lost[name]):
                if t is None:
                    continue
                text = f"lost at {t:.2f} s"
                ax.bar(pos[g], 2 * low, width, bottom=low, fill=False,
                       edgecolor=color(name), hatch="//", lw=0.8)
                ax.text(pos[g], low * 1.15, text, rotation=90, ha="center", va="bottom",
                        fontsize=7, color=color(name))
                drawn.append((c, name, g, text))
        ax.set_xticks(x, groups)
        _log_y(ax)
        ax.set_ylim(bottom=low)
        ax.set_title(c)
        ax.grid(alpha=0.3, axis="y")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.subplots_adjust(**ROW_OF_3)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return drawn


def gain_trace(path: Path, t: np.ndarray, rho: np.ndarray, rho_max: float, title: str,
               t_fault: float | None = None) -> None:
    """The adaptive gain ρ_ii(t) of Eq. 33 with its anti-windup cap."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for i in range(4):
        ax.plot(t, rho[:, i], lw=1.0, label=rf"$\rho_{{{i + 1}{i + 1}}}$")
    if np.isfinite(rho_max):
        ax.axhline(rho_max, color="k", ls="-.", lw=0.8, label=r"$\rho_{max}$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\rho$ [1/s]")
    ax.legend(fontsize=8, ncol=5)
    ax.set_title(title)
    _finish(fig, path, t_fault, ax, SINGLE)


_JOBS: list[tuple[Callable, tuple, dict]] = []  # the forked workers' copy of draw()'s jobs


def _run_job(i: int):
    fn, args, kwargs = _JOBS[i]
    return fn(*args, **kwargs)


def draw(jobs: Sequence[tuple[Callable, tuple, dict]], workers: int | None = None) -> list:
    """Run independent figure jobs ``(function, args, kwargs)``; returns their results in order.

    Matplotlib draws on one core, so with ``fork`` available (Linux) the jobs run in
    ``workers`` forked processes (default: one per core, at most one per job), which inherit
    the jobs instead of unpickling them; elsewhere, or with one worker, one after the other
    in this process.
    """
    workers = min(len(jobs), os.cpu_count() or 1) if workers is None else workers
    if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        return [fn(*args, **kwargs) for fn, args, kwargs in jobs]
    _JOBS[:] = jobs
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as ex:
            return list(ex.map(_run_job, range(len(jobs))))
    finally:
        _JOBS.clear()
