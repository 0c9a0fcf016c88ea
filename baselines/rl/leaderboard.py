"""Score residual agents against their base on the benchmark suite's held-out test split.

    python -m baselines.rl.leaderboard --agents runs/ppo_anfitsm_s0 runs/ppo_ctc_s0 \\
        --n 60 --out results/rl_suite

For every agent (a ``train.py`` run directory): the base alone (the registered controller;
bit for bit the zero residual) and the agent on its own environment (its ``run.json``
env kwargs: base, injection, α, k), on the recoverable track of suite v1's ``test`` split on
the path it was trained on (``suite_path``, default ``paper``).  ``--n`` takes an evenly
spread subset (the split is ordered by family, level and onset, so every other episode
keeps one of each cell's two draws).  One deterministic episode per policy and scenario,
all scenarios of a policy in one batched vector environment.

Statistics: :func:`baselines.stats.summarise` against the base (median ITAE* with a
bootstrap 95 % CI, paired median ratio with CI, paired win rate, sign test).  Written:
``leaderboard.md`` (one table per agent), ``records.json`` (every episode: the engine's
records, with the chatter of the command) and
``learning_curves.png`` (each run's validation curve, :func:`baselines.score.plot_curves`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from baselines.engine import EpisodeRecord, evaluate, resolve_policy
from baselines.stats import format_number, leaderboard_markdown, summarise


def test_episodes(path: str, n: int | None) -> list[Any]:
    """``n`` evenly spread recoverable episodes of suite v1's test split on ``path``."""
    from baselines.rl.train import suite_scenarios

    eps = suite_scenarios("test", path)
    if n is None or n >= len(eps):
        return eps
    idx = np.unique(np.linspace(0, len(eps) - 1, n).round().astype(int))
    return [eps[i] for i in idx]


def score_run(run: Path, which: str, episodes_n: int | None
              ) -> tuple[str, list[EpisodeRecord]]:
    """Records of the base alone (the registered controller, the compiled path: bit for bit
    the residual environment's zero residual) and of the agent of ``run`` (``which``:
    final | best), through the evaluation engine."""
    meta = json.loads((run / "run.json").read_text())
    base = meta["base"]
    sec = meta["config"]
    path = str(sec.get("suite_path", "paper"))
    eps = test_episodes(path, episodes_n)
    spec = run if which == "final" else run / "best_model.zip"
    agent = resolve_policy(str(spec))
    agent.name = f"{base} + {meta['algo']} ({run.name}, {which})"
    base_pol = resolve_policy(base, name=f"{base} alone")
    return base_pol.name, evaluate(eps, [base_pol, agent], progress=False)


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--agents", nargs="+", type=Path, required=True, help="run directories")
    ap.add_argument("--which", choices=("final", "best"), default="final")
    ap.add_argument("--n", type=int, default=60, help="test episodes (evenly spread subset)")
    ap.add_argument("--out", type=Path, default=Path("results") / "rl_suite")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    md, allrec = [], []
    for run in args.agents:
        base_name, recs = score_run(run, args.which, args.n)
        allrec += [r.to_dict() | {"run": str(run)} for r in recs]
        s = summarise(recs, base_name)
        md.append(f"## {run.name}\n\n{leaderboard_markdown(s)}\n")
        for ps in s.policies:
            if ps.comparison is not None:
                c = ps.comparison
                r = c.median_ratio
                print(f"{run.name}: n={ps.n} lost {ps.n_lost} (base "
                      f"{next(p.n_lost for p in s.policies if p.policy == base_name)}), "
                      f"median ratio {format_number(r.estimate)} [{format_number(r.low)}, "
                      f"{format_number(r.high)}], wins {c.wins}/{c.n_pairs} losses "
                      f"{c.losses}", flush=True)
    (args.out / "leaderboard.md").write_text("\n".join(md))
    (args.out / "records.json").write_text(json.dumps(
        [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
          for k, v in r.items()} for r in allrec], indent=1) + "\n")
    runs = [r for r in args.agents if (r / "evaluations.csv").is_file()]
    if runs:
        from baselines.score import plot_curves

        plot_curves(runs, [], args.out / "learning_curves.png")
    print(f"wrote {args.out / 'leaderboard.md'}" + (" and learning_curves.png" if runs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
