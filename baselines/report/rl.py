"""The RL page's data: each trained agent's validation curve and its ratio to its base.

An agent is a policy of meta.json with a ``run_dir`` (a ``train.py`` run directory): its
``evaluations.csv`` (timesteps, mean charged ITAE on the validation scenarios, written by
``baselines.rl.train``) and ``run.json`` (algorithm, base, seed).  Runs of one algorithm on
one base are drawn together: every seed's curve, their median and their range as a band.
The ratio to the base is the paired median ratio ITAE*(agent) / ITAE*(base) on the
recoverable episodes both have (:func:`baselines.stats.paired_median_ratio_ci`).
"""

from __future__ import annotations

import csv
import json
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.report.params import ReportParams
from baselines.report.tables import scenario_key

RATIO_STREAM = 200
"""Random stream of the ratio CIs (0..3: baselines.stats', 100+: the leaderboard views')."""


def read_run(run_dir: Path) -> dict[str, Any] | None:
    """(algo, base, seed, timesteps, curve) of a run directory, None if it has no curve."""
    csv_path, run_json = run_dir / "evaluations.csv", run_dir / "run.json"
    if not csv_path.is_file():
        return None
    with csv_path.open() as fh:
        rows = list(csv.DictReader(fh))
    meta = json.loads(run_json.read_text()) if run_json.is_file() else {}
    return {"algo": meta.get("algo", "?"), "base": meta.get("base", "?"),
            "seed": meta.get("seed"),
            "timesteps": [int(r["timesteps"]) for r in rows],
            "itae": [float(r["mean_itae_charged"]) for r in rows]}


def curves(meta: dict[str, Any], root: Path) -> dict[str, list[dict[str, Any]]]:
    """"ALGO on BASE" -> the runs (policy name, seed, curve), from meta.json's agents."""
    out: dict[str, list[dict[str, Any]]] = {}
    for p in meta["policies"]:
        if not p.get("run_dir"):
            continue
        run = read_run((root / p["run_dir"]) if not Path(p["run_dir"]).is_absolute()
                       else Path(p["run_dir"]))
        if run is not None:
            out.setdefault(f"{run['algo'].upper()} on {base_label(run['base'])}", []).append(
                {"policy": p["name"], **run})
    return out


def band(runs: Sequence[dict[str, Any]]) -> dict[str, list[float]]:
    """Median and range over seeds at the timesteps every run has."""
    common = sorted(set.intersection(*(set(r["timesteps"]) for r in runs)))
    ys = np.array([[dict(zip(r["timesteps"], r["itae"], strict=True))[t] for t in common]
                   for r in runs])
    return {"timesteps": common, "median": np.median(ys, axis=0).tolist(),
            "low": ys.min(axis=0).tolist(), "high": ys.max(axis=0).tolist()}


def base_label(base: str) -> str:
    """The records' name of a registered base controller."""
    from controllers import registry

    return registry.label(base) if base in registry.names() else base


def ratios(records: Sequence[dict[str, Any]], groups: dict[str, list[dict[str, Any]]],
           params: ReportParams) -> list[dict[str, Any]]:
    """Per agent: paired median ratio to its base on the recoverable track [95 % CI]."""
    by: dict[str, dict[str, float]] = {}
    for r in records:
        if r["track"] == "recoverable" and not r["failed"]:
            by.setdefault(r["policy"], {})[scenario_key(r)] = r["itae_star"]
    out = []
    for runs in groups.values():
        for run in runs:
            base = base_label(run["base"])
            mine, theirs = by.get(run["policy"], {}), by.get(base, {})
            keys = sorted(set(mine) & set(theirs))
            row: dict[str, Any] = {"policy": run["policy"], "base": base, "n": len(keys),
                                   "ratio": None}
            if len(keys) >= 2:
                rng = np.random.default_rng([params.seed, zlib.crc32(run["policy"].encode()),
                                             RATIO_STREAM])
                iv = stats.paired_median_ratio_ci([mine[k] for k in keys],
                                                  [theirs[k] for k in keys],
                                                  n_resamples=params.n_resamples, rng=rng)
                row["ratio"] = [iv.estimate, iv.low, iv.high]
            out.append(row)
    return out


__all__ = ["band", "base_label", "curves", "ratios", "read_run"]
