"""A training run's validation curves (its ``evaluations.csv``) as a figure: what the RL
leaderboard and the held-out scoring draw for the runs they score."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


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


__all__ = ["plot_curves"]
