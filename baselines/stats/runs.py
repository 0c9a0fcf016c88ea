"""Statistics over trained agents' runs: the RL benchmark table's rows (RL Zoo's style).

One source of truth for the two places that show the table, the command
``python -m baselines.rl.table`` (over the RL leaderboard's output) and the web report's
RL page (over a benchmark run with agents): both describe each agent as an
:class:`AgentRun` and hand it, with the episode records (dicts as ``records.json`` and
``records.jsonl`` hold them), to :func:`run_rows` and :func:`group_rows`.  This module sits
on the statistics floor, below ``rl`` and ``report``, so both may import it.

* :func:`run_rows`, one row per run: environment steps, the training cost per million
  steps (CPU and wall seconds summed over ``run.json``'s segments), the paired median
  ratio ITAE*(agent) / ITAE*(its base alone) on the recoverable episodes both have, with
  its 95 % paired percentile bootstrap CI (:func:`baselines.stats.paired_median_ratio_ci`,
  the leaderboard's statistic), the admissibility flag and "beats its base" (the CI's
  upper bound below 1).
* :func:`group_rows`, one row per (algorithm, base) over its seeds, as rliable (Agarwal
  et al. 2021) would: the normalised score s = ITAE*(base alone) / ITAE*(agent) per (seed,
  episode) (higher is better, 1 = the base), a matrix runs = seeds x tasks = episodes;
  its IQM with rliable's stratified bootstrap 95 % CI (seeds resampled within each
  episode) and the probability of improvement over PPO on the same base.
* :func:`read_run` and :func:`band`: a run's validation curve and the seeds' median and
  range (the learning-curve figures).
"""

from __future__ import annotations

import csv
import json
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats

RATIO_STREAM = 200
"""Random stream of the ratio CIs (0..3: baselines.stats' summaries, 100+: the leaderboard
views of the report): ``default_rng([seed, crc32(policy), RATIO_STREAM])``."""

REFERENCE_ALGO = "ppo"
"""The algorithm every other one on the same base is compared with (probability of
improvement): chosen, the project's shipped agents are PPO's."""


@dataclass(frozen=True)
class AgentRun:
    """One trained agent as the table sees it.

    :param policy: the agent's name in the records.
    :param base: the records' name of what it is compared with (its base alone, or the
        expert a behaviour-cloning run cloned).
    :param algo: training algorithm (``run.json``'s ``algo``).
    :param base_label: the base controller's display name (groups runs with their seeds).
    :param seed: training seed.
    :param steps: environment steps trained (a cloning run: samples seen).
    :param model_steps: the steps of the model scored when it is not the final one (a
        validation-selected checkpoint, ``run.json``'s ``shipped_model``); None: the final.
    :param cpu_s: process CPU seconds over the training segments (None: not recorded).
    :param wall_s: wall seconds over the training segments (None: not recorded).
    :param admissible: the chattering rule's flag (None: not judged).
    :param run: the records' ``run`` field that marks this agent's own base records (the
        leaderboard scores a base once per agent); None: match on names only.
    """

    policy: str
    base: str
    algo: str
    base_label: str
    seed: int | None = None
    steps: int | None = None
    model_steps: int | None = None
    cpu_s: float | None = None
    wall_s: float | None = None
    admissible: bool | None = None
    run: str | None = None


def base_label(base: str, gains: Mapping[str, Any] | None = None) -> str:
    """The display name of a registered base controller (the records' name of it); with a
    run's pinned ``gains`` that differ from the registry's, the differing ones (at most
    three) follow it, so that runs on two gain sets of one law are two groups."""
    from controllers import registry

    if base not in registry.names():
        return base
    label = registry.label(base)
    diff = registry.pinned_differences(base, gains)
    if not diff:
        return label
    shown = ", ".join(f"{k} {gains[k]:.3g}" for k in diff[:3])
    return f"{label} (pinned {shown}{', ...' if len(diff) > 3 else ''})"


def training_cost(meta: Mapping[str, Any]) -> dict[str, float | int | None]:
    """Steps, CPU and wall seconds of a run from its ``run.json`` (``meta``): the steps
    done (``timesteps_done``, else ``timesteps``) and the sums over ``segments`` (a resumed
    run has one segment per process)."""
    segs = list(meta.get("segments") or [])
    steps = meta.get("timesteps_done", meta.get("timesteps"))

    def total(key: str) -> float | None:
        vals = [s[key] for s in segs if s.get(key) is not None]
        return float(sum(vals)) if vals else None

    return {"steps": None if steps is None else int(steps), "cpu_s": total("cpu_s"),
            "wall_s": total("wall_s")}


def per_million(seconds: float | None, steps: int | None) -> float | None:
    """Seconds per 10^6 steps (None if either is unknown or no step was taken)."""
    if seconds is None or not steps:
        return None
    return seconds * 1e6 / steps


def scenario_key(r: Mapping[str, Any]) -> str:
    """What pairs two policies' records: the episode at one fidelity level."""
    fid = r.get("fidelity", "ideal")
    return r["scenario"] if fid == "ideal" else f"{r['scenario']}@{fid}"


def itae_by_episode(records: Sequence[Mapping[str, Any]], policy: str,
                    run: str | None = None) -> dict[str, float]:
    """episode -> ITAE* of ``policy`` on the recoverable track (failed runs left out),
    restricted to the records of ``run`` when given."""
    return {scenario_key(r): float(r["itae_star"]) for r in records
            if r["policy"] == policy and r["track"] == "recoverable" and not r.get("failed")
            and (run is None or r.get("run") == run)}


def paired_itae(records: Sequence[Mapping[str, Any]], agent: AgentRun
                ) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(episodes, agent's ITAE*, its base's ITAE*) on the recoverable episodes both have."""
    mine = itae_by_episode(records, agent.policy, agent.run)
    theirs = itae_by_episode(records, agent.base, agent.run)
    keys = sorted(set(mine) & set(theirs))
    return (keys, np.array([mine[k] for k in keys], dtype=float),
            np.array([theirs[k] for k in keys], dtype=float))


def run_rows(agents: Sequence[AgentRun], records: Sequence[Mapping[str, Any]], *,
             seed: int = 0, n_resamples: int = 9999) -> list[dict[str, Any]]:
    """The per-run table (module docstring): one JSON-ready row per agent, in order.

    ``ratio`` is [estimate, low, high] (None with fewer than two paired episodes); ``beats``
    is whether the upper bound is below 1 (None without a CI)."""
    out = []
    for a in agents:
        keys, x, b = paired_itae(records, a)
        row: dict[str, Any] = {
            "policy": a.policy, "algo": a.algo, "base": a.base, "base_label": a.base_label,
            "seed": a.seed, "steps": a.steps, "model_steps": a.model_steps,
            "cpu_s_per_M": per_million(a.cpu_s, a.steps),
            "wall_s_per_M": per_million(a.wall_s, a.steps), "n": len(keys), "ratio": None,
            "admissible": a.admissible, "beats": None}
        if len(keys) >= 2:
            rng = np.random.default_rng([seed, zlib.crc32(a.policy.encode()), RATIO_STREAM])
            iv = stats.paired_median_ratio_ci(x, b, n_resamples=n_resamples, rng=rng)
            row["ratio"] = [iv.estimate, iv.low, iv.high]
            row["beats"] = None if iv.high is None else bool(iv.high < 1.0)
        out.append(row)
    return out


def groups(agents: Sequence[AgentRun]) -> dict[tuple[str, str], list[AgentRun]]:
    """(algorithm, base label) -> its runs, ordered by seed."""
    out: dict[tuple[str, str], list[AgentRun]] = {}
    for a in agents:
        out.setdefault((a.algo, a.base_label), []).append(a)
    return {k: sorted(v, key=lambda a: (a.seed is None, a.seed or 0, a.policy))
            for k, v in out.items()}


def normalised_scores(records: Sequence[Mapping[str, Any]], runs: Sequence[AgentRun]
                      ) -> tuple[list[str], np.ndarray]:
    """(episodes, seeds x episodes matrix of ITAE*(base) / ITAE*(agent)) on the episodes
    every run of the group has (an ITAE* of 0 counts as the smallest positive float)."""
    per = []
    for a in runs:
        keys, x, b = paired_itae(records, a)
        per.append(dict(zip(keys, b / np.maximum(x, np.finfo(float).tiny), strict=True)))
    common = sorted(set.intersection(*(set(p) for p in per))) if per else []
    return common, np.array([[p[k] for k in common] for p in per], dtype=float)


def iqm_ci(scores: np.ndarray, *, seed: int = 0, reps: int = 2000
           ) -> list[float | None]:
    """[IQM, low, high] of a runs x tasks score matrix: rliable's ``aggregate_iqm`` with
    its stratified bootstrap 95 % CI (runs resampled within each task; one run: no CI)."""
    from rliable import library as rly
    from rliable import metrics

    point = float(metrics.aggregate_iqm(scores))
    if scores.shape[0] < 2 or scores.shape[1] < 1:
        return [point, None, None]
    with stats.seeded_global_random(seed):
        _, ci = rly.get_interval_estimates(
            {"x": scores}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps)
    return [point, float(ci["x"][0, 0]), float(ci["x"][1, 0])]


def improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's probability of improvement P(X > Y) of two runs x tasks matrices on the
    same tasks (per task the Mann-Whitney U / (n_x n_y), ties counted ½; averaged)."""
    from rliable import metrics

    return float(metrics.probability_of_improvement(x, y))


def group_rows(agents: Sequence[AgentRun], records: Sequence[Mapping[str, Any]], *,
               seed: int = 0, reps: int = 2000) -> list[dict[str, Any]]:
    """The per-(algorithm, base) aggregate over seeds (module docstring), JSON-ready.

    ``p_improve`` is P(this group > PPO's on the same base) on the episodes both groups
    share (None for PPO's own group, or when the base has no PPO group)."""
    grouped = groups(agents)
    mats = {k: normalised_scores(records, runs) for k, runs in grouped.items()}
    out = []
    for (algo, base), runs in grouped.items():
        keys, s = mats[(algo, base)]
        row: dict[str, Any] = {
            "algo": algo, "base_label": base, "seeds": [a.seed for a in runs],
            "n_episodes": len(keys), "iqm": None, "p_improve": None,
            "admissible": sum(bool(a.admissible) for a in runs)}
        if keys:
            row["iqm"] = iqm_ci(s, seed=seed, reps=reps)
        ref = (REFERENCE_ALGO, base)
        if algo != REFERENCE_ALGO and ref in mats and keys:
            rkeys, r = mats[ref]
            both = sorted(set(keys) & set(rkeys))
            if both:
                ix = [keys.index(k) for k in both]
                rx = [rkeys.index(k) for k in both]
                row["p_improve"] = improvement(s[:, ix], r[:, rx])
        out.append(row)
    return out


def _cell(x: float | None, digits: int = 3) -> str:
    return "–" if x is None else stats.format_number(x, digits)


def _interval(v: Sequence[float | None] | None) -> str:
    if v is None:
        return "–"
    if v[1] is None or v[2] is None:
        return f"{_cell(v[0])} (no CI)"
    return f"{_cell(v[0])} [{_cell(v[1])}, {_cell(v[2])}]"


def _flag(v: bool | None, yes: str = "yes", no: str = "no") -> str:
    return "–" if v is None else (yes if v else no)


def run_table_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The per-run table as Markdown (rows of :func:`run_rows`)."""
    head = ("| algorithm | base | seed | env steps | CPU-s / 1M steps (wall-s) | episodes | "
            "ratio to base [95 % CI] | admissible | beats its base |\n"
            "|---|---|---:|---:|---:|---:|---|---|---|\n")
    lines = []
    for r in rows:
        steps = "–" if r["steps"] is None else f"{r['steps']:,}"
        if r.get("model_steps") is not None:  # a validation-selected checkpoint
            steps += f" (scored: {r['model_steps']:,})"
        cost = (f"{_cell(r['cpu_s_per_M'], 4)} ({_cell(r['wall_s_per_M'], 4)})"
                if r["cpu_s_per_M"] is not None or r["wall_s_per_M"] is not None else "–")
        lines.append(f"| {r['algo'].upper()} | {r['base_label']} | "
                     f"{'–' if r['seed'] is None else r['seed']} | {steps} | {cost} | "
                     f"{r['n']} | {_interval(r['ratio'])} | {_flag(r['admissible'])} | "
                     f"{_flag(r['beats'], '**yes**', 'no')} |\n")
    return head + "".join(lines)


def group_table_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The per-(algorithm, base) aggregate as Markdown (rows of :func:`group_rows`)."""
    head = ("| algorithm | base | seeds | episodes | IQM normalised score [95 % CI] | "
            f"P(improvement over {REFERENCE_ALGO.upper()}) | admissible seeds |\n"
            "|---|---|---|---:|---|---:|---:|\n")
    lines = [f"| {r['algo'].upper()} | {r['base_label']} | "
             f"{', '.join('–' if s is None else str(s) for s in r['seeds'])} | "
             f"{r['n_episodes']} | {_interval(r['iqm'])} | {_cell(r['p_improve'])} | "
             f"{r['admissible']} of {len(r['seeds'])} |\n" for r in rows]
    return head + "".join(lines)


def read_run(run_dir: Path) -> dict[str, Any] | None:
    """(algo, base, seed, timesteps, curve, :func:`training_cost`) of a run directory, None
    if it has no curve:
    ``itae`` the validation mean ITAE* (charged), ``ratio`` its ratio to the base's when
    ``evaluations.csv`` has that column (None otherwise)."""
    csv_path, run_json = run_dir / "evaluations.csv", run_dir / "run.json"
    if not csv_path.is_file():
        return None
    with csv_path.open() as fh:
        rows = list(csv.DictReader(fh))
    meta = json.loads(run_json.read_text()) if run_json.is_file() else {}
    has_ratio = bool(rows) and all(r.get("ratio_to_base") not in (None, "") for r in rows)
    return {"algo": meta.get("algo", "?"), "base": meta.get("base", "?"),
            "seed": meta.get("seed"),
            "timesteps": [int(r["timesteps"]) for r in rows],
            "itae": [float(r["mean_itae_charged"]) for r in rows],
            "ratio": [float(r["ratio_to_base"]) for r in rows] if has_ratio else None,
            **training_cost(meta)}


def band(runs: Sequence[Mapping[str, Any]], key: str = "itae") -> dict[str, list[float]]:
    """Median and range over seeds of the curve ``key`` at the timesteps every run has."""
    common = sorted(set.intersection(*(set(r["timesteps"]) for r in runs)))
    ys = np.array([[dict(zip(r["timesteps"], r[key], strict=True))[t] for t in common]
                   for r in runs])
    return {"timesteps": common, "median": np.median(ys, axis=0).tolist(),
            "low": ys.min(axis=0).tolist(), "high": ys.max(axis=0).tolist()}


__all__ = ["REFERENCE_ALGO", "AgentRun", "band", "base_label", "group_rows", "group_table_markdown",
           "groups", "improvement", "iqm_ci", "itae_by_episode", "normalised_scores",
           "paired_itae", "per_million", "read_run", "run_rows", "run_table_markdown",
           "scenario_key", "training_cost"]
