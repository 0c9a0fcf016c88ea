"""Score residual agents against their base on the benchmark suite's held-out test split.

    python -m baselines.rl.leaderboard --agents runs/ppo_anfitsm_s0 runs/ppo_ctc_s0 \\
        --n 60 --out results/rl_suite

For every agent (a ``train.py`` run directory): the base alone (:class:`BaseAlone`, the
zero residual) and the agent, both on the agent's own environment (its ``run.json`` env
kwargs: base, injection, α, k), on the recoverable track of suite v1's ``test`` split on
the path it was trained on (``suite_path``, default ``paper``).  ``--n`` takes an evenly
spread subset (the split is ordered by family, level and onset, so every other episode
keeps one of each cell's two draws).  One deterministic episode per policy and scenario,
all scenarios of a policy in one batched vector environment.

Statistics: :func:`baselines.stats.summarise` against the base (median ITAE* with a
bootstrap 95 % CI, paired median ratio with CI, paired win rate, sign test).  Written:
``leaderboard.md`` (one table per agent), ``records.json`` (every episode, with the RMS
of the agent's residual) and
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

from baselines.rl.agents import ALGOS, env_kwargs_from_config
from baselines.stats import EpisodeRecord, format_number, leaderboard_markdown, summarise
from schonflies_env.envs.residual import BaseAlone
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv


def test_episodes(path: str, n: int | None) -> list[Any]:
    """``n`` evenly spread recoverable episodes of suite v1's test split on ``path``."""
    from baselines.rl.train import suite_scenarios

    eps = suite_scenarios("test", path)
    if n is None or n >= len(eps):
        return eps
    idx = np.unique(np.linspace(0, len(eps) - 1, n).round().astype(int))
    return [eps[i] for i in idx]


def run_batch(policy: Any, base: str, env_kwargs: dict[str, Any],
              episodes: list[Any]) -> list[dict[str, Any]]:
    """One deterministic episode of ``policy`` per suite episode, all in one native vector
    environment; per episode ITAE* (-return / reward_scale, the termination charge
    included), ITAE, ITASE, IASE, lost and the time it ended."""
    from baselines.benchmark.suite import PATHS

    kw = env_kwargs_from_config(env_kwargs)
    c = float(kw.get("reward_scale", 1.0))
    kw.update(scenario=[e.scenario for e in episodes],
              trajectory=PATHS[episodes[0].path])
    n = len(episodes)
    venv = SchonfliesFTCVectorEnv(n, base=base, **kw)
    obs, _ = venv.reset(seed=[int(e.seed) for e in episodes])
    ret = np.zeros(n)
    sq = np.zeros(n)  # sum over agent steps of the mean squared residual
    steps = np.zeros(n, dtype=int)
    done = np.zeros(n, dtype=bool)
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    core = venv.core
    torque = core.injection == "torque"
    unit = core.residual_scale * (core.sim.tau_max if torque else 1.0)
    dt = core.dt
    while not done.all():
        action, _ = policy.predict(obs, deterministic=True)
        a = np.asarray(action, dtype=np.float64)
        live = ~done
        sq[live] += np.mean((unit * np.clip(a[live], -1.0, 1.0)) ** 2, axis=1)
        obs, r, term, trunc, info = venv.step(a)
        ret[live] += r[live]
        steps[live] += 1
        ended = live & (term | trunc)
        fi = info.get("final_info", {})
        for i in np.flatnonzero(ended):
            lost = bool(fi["lost"][i])
            out[i] = {"itae_charged": -ret[i] / c if lost else float(fi["ITAE"][i]),
                      "ITAE": float(fi["ITAE"][i]), "ITASE": float(fi["ITASE"][i]),
                      "IASE": float(fi["IASE"][i]), "lost": lost,
                      "t_end": float(steps[i] * dt),
                      "residual_rms": float(np.sqrt(sq[i] / steps[i])),
                      "residual_unit": "N m" if torque else "rad/s^2"}
        done |= ended
    venv.close()
    return out


def score_run(run: Path, which: str, episodes_n: int | None
              ) -> tuple[str, list[EpisodeRecord], list[dict[str, Any]]]:
    """Records of the base alone and of the agent of ``run`` (``which``: final | best), and
    per record the RMS of the deterministic residual over the episode (its unit: N m for
    the torque injection, rad/s² for the acceleration one; 0 for the base alone)."""
    meta = json.loads((run / "run.json").read_text())
    algo, base = meta["algo"], meta["base"]
    sec = meta["config"]
    env_kwargs = {k: v for k, v in (sec.get("env_kwargs") or {}).items()
                  if k not in ("scenario", "trajectory")}
    path = str(sec.get("suite_path", "paper"))
    eps = test_episodes(path, episodes_n)
    model = ALGOS[algo].load(run / ("model.zip" if which == "final" else "best_model.zip"),
                             device="cpu")
    base_name = f"{base} alone"
    agent_name = f"{base} + {algo} ({run.name}, {which})"
    records, residual = [], []
    for name, pol in ((base_name, BaseAlone()), (agent_name, model)):
        for e, r in zip(eps, run_batch(pol, base, env_kwargs, eps), strict=True):
            records.append(EpisodeRecord(
                policy=name, scenario=e.id, track="recoverable", itae=r["itae_charged"],
                lost=r["lost"], loss_time=r["t_end"] if r["lost"] else None,
                itase=r["ITASE"], iase=r["IASE"]))
            residual.append({"residual_rms": r["residual_rms"],
                             "residual_unit": r["residual_unit"]})
    return base_name, records, residual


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
        base_name, recs, residual = score_run(run, args.which, args.n)
        allrec += [r.__dict__ | x | {"run": str(run)}
                   for r, x in zip(recs, residual, strict=True)]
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
