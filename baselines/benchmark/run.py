"""The benchmark run: every registered controller on the held-out test split, both tracks.

    python -m baselines.benchmark --out results/benchmark [--quick]
    schonflies-benchmark --out results/benchmark

Every controller of :func:`controllers.registry.names` (the registered gains) runs one
episode on every test episode of suite v1 (:mod:`baselines.benchmark.suite`), grouped by
path (one :func:`baselines.runner.run_suite` per path).  Scored by ITAE*
(``SuiteResult.itae_star``: -return, the termination charge of the environment's
return).  Writes into ``--out``:

* ``leaderboard.md`` / ``leaderboard.json`` — the recoverable track (the main score): per
  controller median and mean ITAE* with bootstrap 95 % CIs, lost count, and against
  ANFITSM-TDE the paired difference of medians (paired bootstrap CI), the win rate (Wilson
  CI) and an exact sign test (:func:`baselines.stats.summarise`); the same per fault kind;
  the unrecoverable track scored by time to loss and by the state at the loss;
* ``episodes.md`` — every episode's cell (a lost run reads "lost at t s");
* ``box_recoverable.png`` (lost runs drawn apart, never as values), ``box_<kind>.png``,
  ``unrecoverable.png``;
* the FDI benchmark (:mod:`baselines.benchmark.fdi`): ``fdi.md``, ``fdi.json``, ``fdi_*.png``.

``--quick`` (CI): the paper path only, every 6th recoverable and every 4th unrecoverable
test episode, 999 bootstrap resamples, the suite file loaded without regenerating it.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.benchmark import fdi as fdi_bench
from baselines.benchmark.scoring import episode_records, group_of, state_at_loss
from baselines.benchmark.suite import PATHS, Suite, SuiteEpisode, load_suite
from baselines.runner import run_suite
from controllers import registry
from controllers.registry import make_controller

BASELINE = "anfitsm"
"""The controller every other is paired against (the paper's method)."""
QUICK_STRIDE = {"recoverable": 6, "unrecoverable": 4}
"""chosen: --quick keeps every 6th recoverable / 4th unrecoverable test episode of one path."""
QUICK_PATH = "paper"
N_RESAMPLES = {False: 9999, True: 999}
"""Bootstrap resamples per interval (full run / --quick)."""


def scored_episodes(suite: Suite, quick: bool = False) -> list[SuiteEpisode]:
    """The scored episodes: the whole test split, or the --quick subset."""
    eps = suite.select(split="test")
    if not quick:
        return eps
    out = []
    for track, stride in QUICK_STRIDE.items():
        out += suite.select(split="test", track=track, path=QUICK_PATH)[::stride]
    return out


def run_controllers(episodes: Sequence[SuiteEpisode], names: Sequence[str],
                    progress: bool = True) -> tuple[list[stats.EpisodeRecord], dict[str, Any]]:
    """Every controller on every episode, grouped by path.

    :returns: (records, state at the loss per lost unrecoverable record ``"policy|id" ->
        dict``, and under ``"effort"`` per recoverable record (mean |Δτ| [N m], time at
        the torque limit [s]) as the tuning procedure measures them).
    """
    labels = {n: registry.label(n) for n in names}
    ctrls = {n: make_controller(n) for n in names}
    by_path: dict[str, list[SuiteEpisode]] = {}
    for e in episodes:
        by_path.setdefault(e.path, []).append(e)
    records: list[stats.EpisodeRecord] = []
    rest: dict[str, Any] = {}
    effort: dict[str, tuple[float, float]] = {}
    for path, eps in by_path.items():
        traj = PATHS[path]
        for track in ("recoverable", "unrecoverable"):
            sub = [e for e in eps if e.track == track]
            if not sub:
                continue
            desc = f"{path}/{track}" if progress else False
            if track == "recoverable":
                res = run_suite(ctrls, [e.scenario for e in sub], trajectory=traj,
                                progress=desc)
                records += episode_records(res, sub, labels)
                for i, n in enumerate(res.controllers):
                    for j, e in enumerate(sub):
                        effort[f"{labels[n]}|{e.id}"] = (float(res.mean_dtau[i, j]),
                                                         float(res.time_at_limit[i, j]))
                continue
            # unrecoverable: one controller at a time, keeping the true state for the loss
            for n, c in ctrls.items():
                res = run_suite({n: c}, [e.scenario for e in sub], trajectory=traj,
                                progress=f"{desc} {n}" if progress else False, logs=("true",))
                recs = episode_records(res, sub, labels)
                records += recs
                ke, speed = state_at_loss(res.logs["true"][n])
                for j, r in enumerate(recs):
                    if r.lost:
                        rest[f"{r.policy}|{r.scenario}"] = {
                            "kinetic_energy": None if math.isnan(ke[j]) else float(ke[j]),
                            "peak_speed": None if math.isnan(speed[j]) else float(speed[j])}
    rest["effort"] = effort
    return records, rest


def _interval_md(iv: stats.Interval, digits: int = 3) -> str:
    f = stats.format_number
    return "—" if iv.estimate is None else (f"{f(iv.estimate, digits)} [{f(iv.low, digits)}, "
                                            f"{f(iv.high, digits)}]")


def rest_summary(records: Sequence[stats.EpisodeRecord], rest: dict[str, Any],
                 n_resamples: int) -> list[dict[str, Any]]:
    """Per policy on the unrecoverable track: median kinetic energy and peak joint speed at
    the loss (percentile bootstrap 95 % CIs) over its lost runs."""
    out = []
    for policy in sorted({r.policy for r in records if r.track == "unrecoverable"}):
        lost = [rest[f"{r.policy}|{r.scenario}"] for r in records
                if r.track == "unrecoverable" and r.policy == policy and r.lost]
        row: dict[str, Any] = {"policy": policy, "lost": len(lost)}
        for key in ("kinetic_energy", "peak_speed"):
            v = np.array([d[key] for d in lost if d[key] is not None], dtype=float)
            row[key] = (None if not len(v) else
                        stats.median_ci(v, n_resamples=n_resamples).__dict__)
        out.append(row)
    return out


def _rest_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["State at the loss (the last sample before it), median over the lost runs "
             "[95 % percentile-bootstrap CI]; lower is a safer hand-over to a protective "
             "stop.", "",
             "| policy | lost runs | kinetic energy ½Θ̇ᵀMΘ̇ [J] | peak joint speed [rad/s] |",
             "|---|---:|---:|---:|"]
    for r in rows:
        cells = [("—" if r[k] is None else _interval_md(stats.Interval(**r[k])))
                 for k in ("kinetic_energy", "peak_speed")]
        lines.append(f"| {r['policy']} | {r['lost']} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def unrecoverable_plot(records: Sequence[stats.EpisodeRecord], rest: dict[str, Any],
                       path: Path) -> Path:
    """Time to loss and kinetic energy at the loss per policy (unrecoverable track)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pol = sorted({r.policy for r in records if r.track == "unrecoverable"})
    fig = Figure(figsize=(max(6.0, 1.6 * len(pol) + 3), 4.0))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    times, energy, never = [], [], []
    for p in pol:
        rs = [r for r in records if r.track == "unrecoverable" and r.policy == p]
        times.append([r.loss_time for r in rs if r.lost] or [math.nan])
        energy.append([rest[f"{p}|{r.scenario}"]["kinetic_energy"] or math.nan
                       for r in rs if r.lost] or [math.nan])
        never.append(sum(not r.lost for r in rs))
    pos = np.arange(1, len(pol) + 1)
    ax1.boxplot(times, positions=pos, widths=0.5, showfliers=True)
    for p_, k in zip(pos, never, strict=True):
        if k:
            ax1.annotate(f"never lost: {k}", (p_, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(0, -12), textcoords="offset points", ha="center", fontsize=8)
    ax1.set_ylabel("time to loss [s] (later is better)")
    ax2.boxplot([np.array(e, dtype=float)[np.isfinite(e)] for e in energy], positions=pos,
                widths=0.5)
    ax2.set_yscale("log")
    ax2.set_ylabel("kinetic energy at the loss [J]")
    for ax in (ax1, ax2):
        ax.set_xticks(pos, pol, rotation=30, ha="right")
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Unrecoverable track", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def write_report(records: list[stats.EpisodeRecord], rest: dict[str, Any],
                 episodes: Sequence[SuiteEpisode], out: Path, n_resamples: int,
                 meta: dict[str, Any]) -> dict[str, Any]:
    """leaderboard.md/.json, episodes.md and the plots from the records."""
    out.mkdir(parents=True, exist_ok=True)
    base = registry.label(BASELINE)
    summ = stats.summarise(records, base, "recoverable", n_resamples=n_resamples)
    groups = {e.id: group_of(e) for e in episodes}
    kinds = sorted({groups[e.id] for e in episodes if e.track == "recoverable"})
    per_kind = {}
    for k in kinds:
        recs = [r for r in records if groups[r.scenario] == k]
        per_kind[k] = stats.summarise(recs, base, "recoverable", n_resamples=n_resamples)
    unrec = [r for r in records if r.track == "unrecoverable"]
    loss = stats.unrecoverable_summary(unrec) if unrec else None
    rest_rows = rest_summary(records, rest, n_resamples) if unrec else []

    doc = {"meta": meta, "itae_star": "ITAE with the termination charge "
           "(the environment's -return, baselines.runner.SuiteResult.itae_star)",
           "recoverable": stats.leaderboard_json(summ),
           "per_kind": {k: stats.leaderboard_json(s) for k, s in per_kind.items()},
           "unrecoverable": {"time_to_loss": None if loss is None else loss.to_dict(),
                             "state_at_loss": rest_rows}}
    (out / "leaderboard.json").write_text(json.dumps(doc, indent=1))

    pols = [r["policy"] for r in stats.leaderboard_json(summ)["rows"]]  # ranked
    n_rec = sum(e.track == "recoverable" for e in episodes)
    lines = [f"# Benchmark leaderboard (suite {meta['suite']}, test split"
             f"{', --quick subset' if meta['quick'] else ''})", "",
             f"{n_rec} recoverable and {len(episodes) - n_rec} unrecoverable held-out episodes; "
             f"controllers: {', '.join(meta['controllers'])} (registered gains). ITAE* = ITAE "
             "of Eq. 45 with the termination charge: a lost run is charged at the error bound "
             "from the loss to the end (the environment's return), so a lost run enters the "
             "statistics as a large ITAE*, never as its partial integral. Median CIs: "
             f"percentile bootstrap; mean CIs: BCa bootstrap ({n_resamples} resamples); "
             "Δmedian: paired percentile bootstrap of median(policy) − median(baseline); win "
             "rate: Wilson score interval; sign test: exact, two-sided, ties dropped.", "",
             "## Recoverable track (the main score)", "", stats.leaderboard_markdown(summ),
             "## Per fault kind (recoverable track)", ""]
    for k, s in per_kind.items():
        lines += [f"### {k}", "", stats.leaderboard_markdown(s)]
    eff = rest.get("effort", {})
    if eff:
        lines += ["## Effort on the recoverable track", "",
                  "Median over episodes [95 % percentile-bootstrap CI] of the tuning "
                  "procedure's chattering measure mean |Δτ| (worst actuator, N m per period) "
                  "and the fraction of episodes with any time at the torque limit.", "",
                  "| policy | median mean\\|Δτ\\| [N m] | episodes at the limit |",
                  "|---|---:|---:|"]
        doc["effort"] = {}
        for pol in pols:
            v = [x for k, x in eff.items() if k.split("|")[0] == pol]
            if not v:
                continue
            md = stats.median_ci([a for a, _ in v], n_resamples=n_resamples)
            lim = sum(b > 0 for _, b in v)
            doc["effort"][pol] = {"mean_dtau_median": asdict(md), "at_limit": lim,
                                  "episodes": len(v)}
            lines.append(f"| {pol} | {_interval_md(md)} | {lim}/{len(v)} |")
        lines.append("")
        (out / "leaderboard.json").write_text(json.dumps(doc, indent=1))
    if loss is not None:
        lines += ["## Unrecoverable track", "", stats.unrecoverable_markdown(loss),
                  _rest_markdown(rest_rows)]
    lines += ["Per-episode cells: `episodes.md`. Figures: `box_recoverable.png`, "
              "`box_<kind>.png`, `unrecoverable.png`.", ""]
    (out / "leaderboard.md").write_text("\n".join(lines))

    ep_md = ["# Every episode (ITAE*, or \"lost at t s\")", ""]
    for track in ("recoverable", "unrecoverable"):
        if any(r.track == track for r in records):
            ep_md += [f"## {track}", "", stats.scenario_table_markdown(records, track, pols)]
    (out / "episodes.md").write_text("\n".join(ep_md))

    stats.box_plot(records, out / "box_recoverable.png", "recoverable")
    for k in kinds:
        stats.box_plot([r for r in records if groups[r.scenario] == k], out / f"box_{k}.png",
                       "recoverable")
    if unrec:
        unrecoverable_plot(records, rest, out / "unrecoverable.png")
    return doc


def run(out: Path, quick: bool = False, names: Sequence[str] | None = None,
        progress: bool = True, fdi: bool = True) -> dict[str, Any]:
    """The whole benchmark (controllers, then FDI); returns the leaderboard's JSON."""
    t0 = time.perf_counter()
    suite = load_suite(check=not quick)
    names = tuple(registry.names() if names is None else names)
    if BASELINE not in names:
        raise ValueError(f"the benchmark pairs every controller against {BASELINE!r}")
    episodes = scored_episodes(suite, quick)
    records, rest = run_controllers(episodes, names, progress)
    t_run = time.perf_counter() - t0
    meta = {"suite": suite.version, "split": "test", "quick": quick,
            "controllers": [registry.label(n) for n in names], "episodes": len(episodes),
            "run_s": round(t_run, 1)}
    doc = write_report(records, rest, episodes, out, N_RESAMPLES[quick], meta)
    if fdi:
        fdi_bench.run(suite, out, quick=quick, progress=progress)
    doc["meta"]["total_s"] = round(time.perf_counter() - t0, 1)
    return doc


def main(argv: list[str] | None = None) -> int:
    """``schonflies-benchmark``: the benchmark (``--write``: rewrite the suite file only)."""
    ap = argparse.ArgumentParser(description="The versioned benchmark suite: leaderboard, "
                                 "per-kind tables, unrecoverable track, FDI benchmark.")
    ap.add_argument("--out", type=Path, default=Path("results/benchmark"))
    ap.add_argument("--quick", action="store_true", help="a small subset (CI)")
    ap.add_argument("--controllers", nargs="+", default=None,
                    help="a subset of the registered controllers (default: all)")
    ap.add_argument("--no-fdi", action="store_true", help="skip the FDI benchmark")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--write", action="store_true",
                    help="only rewrite the shipped suite file from its generator")
    ap.add_argument("--counts", action="store_true", help="only print the suite's counts")
    args = ap.parse_args(argv)
    if args.write or args.counts:
        from baselines.benchmark.suite import main as suite_main
        return suite_main(["--write"] if args.write else [])
    doc = run(args.out, args.quick, args.controllers, not args.no_progress, not args.no_fdi)
    print((args.out / "leaderboard.md").read_text().split("## Per fault kind")[0])
    print(f"wrote {args.out} in {doc['meta']['total_s']} s")
    return 0


__all__ = ["BASELINE", "main", "run", "run_controllers", "scored_episodes", "write_report"]
