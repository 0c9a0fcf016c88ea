"""A training run's validation curves (its ``evaluations.csv``) as a figure: what the RL
leaderboard and the held-out scoring draw for the runs they score."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.stats.runs import band


def plot_curves(runs: Sequence[Path], path: Path,
                labels: Mapping[Path, str] | None = None) -> None:
    """Validation curves of each run (``evaluations.csv``): mean ITAE* against agent
    steps (the first point is the untrained agent, i.e. the base), and the median over
    the validation scenarios of ITAE* relative to that first point; a run is labelled
    ``labels[run]`` (default: its folder's name)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10.0, 3.8))
    for run in runs:
        f = run / "evaluations.csv"
        if not f.is_file():
            continue
        rows = list(csv.DictReader(f.open()))
        t = np.array([int(r["timesteps"]) for r in rows])
        y = np.array([float(r["mean_itae_charged"]) for r in rows])
        per = np.array([[float(v) for v in r["per_scenario_itae_charged"].split()]
                        for r in rows])
        label = (labels or {}).get(run, run.name).replace(" (best val.)", "")
        line, = ax.plot(t, y, marker=".", label=label)
        ax.axhline(y[0], color=line.get_color(), ls=":", lw=1)
        ax2.plot(t, np.median(per / per[0], axis=1), marker=".", color=line.get_color(),
                 label=label)
    ax.set_yscale("log")
    ax.set_xlabel("agent steps (all sub-environments)")
    ax.set_ylabel("validation mean ITAE* [rad s²]")
    ax.set_title("deterministic policy on the validation scenarios\n"
                 "(dotted: step 0, the untrained agent = its base)", fontsize=9)
    ax2.axhline(1.0, color="0.5", ls=":", lw=1)
    ax2.set_yscale("log")
    ax2.set_xlabel("agent steps (all sub-environments)")
    ax2.set_ylabel("median over scenarios of ITAE* / ITAE*(step 0)")
    ax2.set_title("relative to the base, scenario by scenario\n(below 1: the residual helps)",
                  fontsize=9)
    for a in (ax, ax2):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def relative_curve(run: Mapping[str, Any]) -> list[float]:
    """A run's validation curve relative to its base (:func:`baselines.stats.runs.read_run`):
    ``ratio_to_base`` (median ITAE* / the base's median, the leaderboard's statistic) when
    its ``evaluations.csv`` has it, else the mean ITAE* over step 0's (the untrained agent,
    i.e. the base; older runs)."""
    if run.get("ratio") is not None:
        return list(run["ratio"])
    return [y / run["itae"][0] for y in run["itae"]]


def plot_seed_curves(groups: Mapping[str, Sequence[Mapping[str, Any]]], path: Path) -> None:
    """One panel per (algorithm, base) group: every seed's validation curve relative to
    the base thin, the median over seeds thick (at the timesteps every seed has), 1 = the
    base (below: the residual helps).  ``groups``: label -> runs of
    :func:`baselines.stats.runs.read_run`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(groups))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False, sharey=True)
    for ax, (label, runs) in zip(axes[0], groups.items(), strict=False):
        rel = [{"timesteps": r["timesteps"], "y": relative_curve(r), "seed": r["seed"]}
               for r in runs]
        exact = all(r.get("ratio") is not None for r in runs)
        for r in rel:
            ax.plot(r["timesteps"], r["y"], lw=0.8, alpha=0.6, label=f"seed {r['seed']}")
        b = band(rel, key="y")
        ax.plot(b["timesteps"], b["median"], lw=2.6, color="k",
                label=f"median of {len(rel)} seed(s)")
        ax.axhline(1.0, color="0.5", ls=":", lw=1)
        ax.set_yscale("log")
        ax.set_title(label + ("" if exact else "\n(mean ITAE* / step 0: no ratio_to_base)"),
                     fontsize=9)
        ax.set_xlabel("environment steps")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("validation ITAE* ratio to the base")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


__all__ = ["plot_curves", "plot_seed_curves", "relative_curve"]
