"""The RL page's data: each trained agent's validation curve and its row of the RL table.

An agent is a policy of meta.json with a ``run_dir`` (a ``train.py`` run directory): its
``evaluations.csv`` (timesteps, mean charged ITAE on the validation scenarios, written by
``baselines.rl.train``) and ``run.json`` (algorithm, base, seed, training cost).  Runs of
one algorithm on one base are drawn together: every seed's curve, their median and their
range as a band.  Each agent's row (:func:`baselines.stats.runs.run_rows`, the rows of
``python -m baselines.rl.table`` too): the paired median ratio ITAE*(agent) / ITAE*(base)
on the recoverable episodes both have with its CI, the training cost per million steps,
the admissibility flag and whether it beats its base.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.report.params import ReportParams
from baselines.stats import runs as runstats
from baselines.stats.runs import RATIO_STREAM, band, base_label, read_run

__all__ = ["RATIO_STREAM", "band", "base_label", "curves", "ratios", "read_run"]


def curves(meta: dict[str, Any], root: Path) -> dict[str, list[dict[str, Any]]]:
    """"ALGO on BASE" -> the runs (policy name, admissibility flag, seed, curve, cost),
    from meta.json's agents."""
    out: dict[str, list[dict[str, Any]]] = {}
    for p in meta["policies"]:
        if not p.get("run_dir"):
            continue
        run = read_run((root / p["run_dir"]) if not Path(p["run_dir"]).is_absolute()
                       else Path(p["run_dir"]))
        if run is not None:
            out.setdefault(f"{run['algo'].upper()} on {base_label(run['base'])}", []).append(
                {"policy": p["name"], "admissible": p.get("admissible"), **run})
    return out


def agent_runs(groups: dict[str, list[dict[str, Any]]]) -> list[runstats.AgentRun]:
    """The page's agents as the RL table's :class:`~baselines.stats.runs.AgentRun` (each
    compared with its base controller as this run's records name it)."""
    return [runstats.AgentRun(policy=run["policy"], base=base_label(run["base"]),
                              algo=run["algo"], base_label=base_label(run["base"]),
                              seed=run["seed"], steps=run["steps"], cpu_s=run["cpu_s"],
                              wall_s=run["wall_s"], admissible=run.get("admissible"))
            for runs in groups.values() for run in runs]


def ratios(records: Sequence[dict[str, Any]], groups: dict[str, list[dict[str, Any]]],
           params: ReportParams) -> list[dict[str, Any]]:
    """Per agent: its row of the RL table (:func:`baselines.stats.runs.run_rows`: the paired
    median ratio to its base on the recoverable track [95 % CI], cost, flags)."""
    return runstats.run_rows(agent_runs(groups), records, seed=params.seed,
                             n_resamples=params.n_resamples)
