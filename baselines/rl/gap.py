"""Residual agents across the sim-to-sim gap: every agent and its base alone on each plant
fidelity level (docs/fidelity.md "Residual RL across the gap").

    python -m baselines.rl.gap --agents baselines/rl/trained/ppo_anfitsm_s0 runs/dr/s0 ...
        [--levels ideal industrial worn] [--n 60] [--out results/rl_gap]

Per agent and level: the agent and its base alone (the zero residual on the agent's own
environment and base gains, :func:`baselines.rl.leaderboard.score_run`) on the same held-out
episodes (the recoverable test split of the agent's training path, ``--n`` evenly spread),
both on that level's plant (``fidelity`` over the agent's deployment kwargs; the agent's
and the base's model stay rigid).  Statistics: :func:`baselines.stats.summarise` against
the base (median ITAE* with its bootstrap CI, the paired median ratio with CI, wins/losses).
The agent's training plant is read from its run (``train_fidelity``: domain-randomised).

``--against`` pairs agents with agents: run i of ``--agents`` against run i of
``--against`` (e.g. a domain-randomised agent against the ideal-trained agent of the same
seed), on each level the paired ratio median ITAE*(agent) / median ITAE*(other) over the
same episodes with its paired bootstrap CI, and wins/losses (:func:`paired_rows`).
Written: ``gap.md`` (the tables), ``gap.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from baselines.rl.leaderboard import score_run
from baselines.stats import (
    Interval,
    format_interval,
    paired_median_ratio_ci,
    summarise,
    win_counts,
)
from schonflies_env.sim.fidelity import LEVEL_NAMES


def trained_on(run: Path) -> str:
    """"ideal" or "randomised" (a run whose config draws the plant: ``train_fidelity``)."""
    meta = json.loads((run / "run.json").read_text())
    return "randomised" if meta["config"].get("train_fidelity") else "ideal"


def gap_rows(runs: list[Path], levels: list[str], n: int | None,
             which: str = "final", keep: dict[tuple[str, str], dict[str, Any]] | None = None
             ) -> list[dict[str, Any]]:
    """One row per (agent, level): the agent's and its base's median ITAE* with CIs, the
    paired median ratio agent / base with CI, wins and losses, lost counts.  ``keep``: filled
    with each (run, level)'s agent records by episode (what :func:`paired_rows` pairs)."""
    rows = []
    for run in runs:
        for lv in levels:
            base_name, recs, _ = score_run(run, which, n, deploy={"fidelity": lv})
            if keep is not None:
                keep[(str(run), lv)] = {r.scenario: r for r in recs if r.policy != base_name}
            s = summarise(recs, base_name)
            agent = next(p for p in s.policies if p.comparison is not None)
            base = next(p for p in s.policies if p.policy == base_name)
            c = agent.comparison
            rows.append({"agent": run.name, "run": str(run), "trained_on": trained_on(run),
                         "level": lv, "n": c.n_pairs, "lost_base": base.n_lost,
                         "lost": agent.n_lost, "median": agent.median, "base_median": base.median,
                         "ratio": c.median_ratio, "wins": c.wins, "losses": c.losses})
            print(f"{run.name} @ {lv}: ratio {format_interval(c.median_ratio)}, "
                  f"W/L {c.wins}/{c.losses}", flush=True)
    return rows


def paired_rows(pairs: list[tuple[Path, Path]], levels: list[str],
                kept: dict[tuple[str, str], dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (agent, other agent, level): median ITAE*(agent) / median ITAE*(other)
    over the episodes both were scored on, with the paired bootstrap CI
    (:func:`baselines.stats.paired_median_ratio_ci`), and wins/losses."""
    rows = []
    for a, b in pairs:
        for lv in levels:
            ra, rb = kept[(str(a), lv)], kept[(str(b), lv)]
            ids = sorted(set(ra) & set(rb))
            x = np.array([ra[i].itae_star for i in ids])
            y = np.array([rb[i].itae_star for i in ids])
            w, _, lo = win_counts(x, y)
            rows.append({"agent": a.name, "run": str(a), "against": b.name,
                         "against_run": str(b), "level": lv, "n": len(ids),
                         "ratio": paired_median_ratio_ci(x, y), "wins": w, "losses": lo,
                         "lost": sum(ra[i].lost for i in ids),
                         "lost_against": sum(rb[i].lost for i in ids)})
            print(f"{a.name} vs {b.name} @ {lv}: ratio {format_interval(rows[-1]['ratio'])}, "
                  f"W/L {w}/{lo}", flush=True)
    return rows


def paired_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| agent | against | level | episodes | lost: other → agent | ratio agent / other "
             "[95 % CI, paired] | W/L |", "|---|---|---|---:|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['agent']} | {r['against']} | {r['level']} | {r['n']} | "
                     f"{r['lost_against']} → {r['lost']} | {format_interval(r['ratio'])} | "
                     f"{r['wins']}/{r['losses']} |")
    return "\n".join(lines)


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| agent | trained on | level | episodes | lost: base → agent | base median "
             "ITAE* [95 % CI] | agent median ITAE* [95 % CI] | ratio to base [95 % CI, "
             "paired] | W/L |", "|---|---|---|---:|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['agent']} | {r['trained_on']} | {r['level']} | {r['n']} | "
                     f"{r['lost_base']} → {r['lost']} | {format_interval(r['base_median'])} | "
                     f"{format_interval(r['median'])} | {format_interval(r['ratio'])} | "
                     f"{r['wins']}/{r['losses']} |")
    return "\n".join(lines)


def _json(r: dict[str, Any]) -> dict[str, Any]:
    def iv(x: Interval) -> dict[str, Any]:
        return {"estimate": x.estimate, "low": x.low, "high": x.high}
    return {**r, **{k: iv(r[k]) for k in ("median", "base_median", "ratio")}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", nargs="+", type=Path, required=True, help="run directories")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--n", type=int, default=60,
                    help="test episodes (evenly spread subset; 0: all of the path's)")
    ap.add_argument("--which", choices=("final", "best"), default="final")
    ap.add_argument("--against", nargs="+", type=Path, default=[],
                    help="run directories, one per --agents entry: each agent is also "
                         "compared with this one, episode by episode, on every level")
    ap.add_argument("--out", type=Path, default=Path("results") / "rl_gap")
    args = ap.parse_args(argv)
    for run in [*args.agents, *args.against]:
        if not (run / "run.json").is_file():
            ap.error(f"{run} is not a train.py run directory (no run.json)")
    if args.against and len(args.against) != len(args.agents):
        ap.error(f"--against needs one run per --agents entry ({len(args.agents)}), got "
                 f"{len(args.against)}")
    kept: dict[tuple[str, str], dict[str, Any]] = {}
    runs = list(dict.fromkeys([*args.agents, *args.against]))
    rows = gap_rows(runs, args.levels, args.n or None, args.which, keep=kept)
    paired = paired_rows(list(zip(args.agents, args.against, strict=False)), args.levels, kept)
    md = markdown(rows) + ("\n\n" + paired_markdown(paired) if paired else "")
    print(md)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "gap.md").write_text(md + "\n")
    doc = {"rows": [_json(r) for r in rows],
           "paired": [{**r, "ratio": {"estimate": r["ratio"].estimate, "low": r["ratio"].low,
                                      "high": r["ratio"].high}} for r in paired]}
    (args.out / "gap.json").write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
