"""``schonflies VERB [ARGS ...]``: the one command over the project's command-line tools.

This module holds :data:`VERBS` (each verb, the tool that runs it and a one-line
description) and :func:`main`, the ``schonflies`` console script (and ``python -m
baselines``).  ``main`` imports only the chosen verb's module, so ``schonflies --help``
imports neither numba nor torch, and passes the rest of the command line unchanged to the
tool's own ``main(argv)``.  While the tool runs, ``sys.argv`` reads ``["schonflies VERB",
*ARGS]``, so its help's prog line and any command it records (run provenance) name the
command that was typed.  Every tool keeps its own entry point: ``python -m baselines.X``,
``python train.py`` and the ``schonflies-*`` console scripts (aliases).
"""

from __future__ import annotations

import difflib
import importlib
import sys
from collections.abc import Callable, Sequence

PROG = "schonflies"

VERBS: dict[str, tuple[str, str]] = {
    # verb: ("module" or "module:function" (default function: main), "one-line description")
    "paper": ("baselines.paper", "the paper's comparison: figures, table and verdicts "
              "(Figs. 5-12, Eq. 45)"),
    "benchmark": ("baselines.benchmark.run", "the versioned benchmark suite: leaderboards, FDI "
                  "benchmark, web report"),
    "tune": ("baselines.tuning", "fair tuning of every controller by one procedure "
             "(--scans: the sensitivity scans)"),
    "train": ("baselines.rl.train", "train a residual RL agent with Stable-Baselines3 "
              "(--seeds: a seed sweep)"),
    "report": ("baselines.report.__main__", "the benchmark's static HTML report from a "
               "results folder"),
    "score": ("baselines.score", "score analytic controllers and trained agents on the "
              "held-out scenario suite"),
    "animate": ("baselines.animate", "a GIF or MP4 of one episode of a controller, with the "
                "FDI's flags"),
    "datasets": ("baselines.rl.datasets", "the analytic laws' train-split episodes as Minari "
                 "datasets"),
    "offline": ("baselines.rl.offline", "behaviour cloning of an analytic law from its Minari "
                "dataset"),
    "leaderboard": ("baselines.rl.leaderboard", "residual agents against their base on the "
                    "held-out test split"),
    "rl-table": ("baselines.rl.table", "the RL benchmark table (RL Zoo's style) from "
                 "leaderboard outputs and their runs"),
    "ship": ("baselines.rl.ship", "copy a training run into the repository as a shipped agent"),
    "sweep": ("baselines.rl.sweep:compare_main", "whether two seed sweeps trained the same "
              "weights (a sweep: train --seeds)"),
    "gap": ("baselines.rl.gap", "residual agents and their bases on each plant fidelity level"),
    "diagnose": ("baselines.rl.diagnose", "why an off-policy agent trails: its critic, "
                 "exploration and action scale"),
    "calibrate": ("baselines.benchmark.calibrate", "calibrate the FDI's thresholds on "
                  "fault-free runs (a fidelity level's split or own trace files)"),
    "fidelity": ("baselines.fidelity_track", "the robustness track: every controller at each "
                 "plant fidelity level"),
    "pareto": ("baselines.pareto", "the two-objective choice of the trajectory's time ratios "
               "(k1, k2)"),
    "margin": ("baselines.tuning.margin", "the tuning rules' train-side margins, measured "
               "(--cpu: across CPUs)"),
    "chunks": ("baselines.engine.chunks", "the benchmark's episodes x controllers through an "
               "executor, as JSONL records"),
    "portability": ("baselines.engine.portability", "the perturbed lane's variables "
                    "(env $(schonflies portability) COMMAND)"),
}
"""Every verb of ``schonflies``: verb -> (the tool's module, one line for the verb list)."""


def usage() -> str:
    """``schonflies --help``: the usage line and every verb with its line."""
    width = max(map(len, VERBS))
    return "\n".join([
        f"usage: {PROG} VERB [ARGS ...]    ({PROG} VERB --help: the verb's own options)",
        "",
        "The Schönflies FTC benchmark's command-line tools, one verb each.",
        "",
        "verbs:",
        *(f"  {verb:<{width}}  {line}" for verb, (_, line) in VERBS.items()),
        "",
        "options:",
        f"  {'-h, --help':<{width}}  this list",
        f"  {'--version':<{width}}  the package version",
    ])


def tool(verb: str) -> Callable[[list[str]], int | None]:
    """The ``main(argv)`` of a verb's tool (its module imported now)."""
    module, _, function = VERBS[verb][0].partition(":")
    return getattr(importlib.import_module(module), function or "main")


def main(argv: Sequence[str] | None = None) -> int:
    """``schonflies VERB [ARGS ...]``: run VERB's tool on ARGS; its exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage())
        return 0
    verb, rest = args[0], args[1:]
    if verb == "--version":
        from schonflies_env import __version__

        print(f"{PROG} {__version__}")
        return 0
    if verb not in VERBS:
        close = difflib.get_close_matches(verb, VERBS, n=3)
        hint = f"did you mean {' or '.join(close)}? " if close else ""
        print(f"{PROG}: error: unknown verb {verb!r}; {hint}verbs: {', '.join(VERBS)} "
              f"({PROG} --help)", file=sys.stderr)
        return 2
    run = tool(verb)
    saved = sys.argv
    sys.argv = [f"{PROG} {verb}", *rest]  # argparse's default prog; the recorded command
    try:
        rc = run(rest)
    finally:
        sys.argv = saved
    return 0 if rc is None else int(rc)


if __name__ == "__main__":
    raise SystemExit(main())
