"""Score residual agents against their base on the benchmark suite's held-out test split.

    python -m baselines.rl.leaderboard --agents runs/ppo_anfitsm_s0 runs/ppo_ctc_s0 \\
        --n 60 --out results/rl_suite
    python -m baselines.rl.leaderboard --agents baselines/rl/trained/*/ --all-paths --n 0
        # the full test split: every recoverable test episode of the three paths

For every agent (a ``train.py`` run directory): the base alone (:class:`BaseAlone`, the
zero residual) and the agent, both on the agent's own environment (its ``run.json`` env
kwargs: base, injection, α, k), on the recoverable track of suite v1's ``test`` split on
the path it was trained on (``suite_path``, default ``paper``).  ``--n`` takes an evenly
spread subset (the split is ordered by family, level and onset, so every other episode
keeps one of each cell's two draws).  One deterministic episode per policy and scenario,
all scenarios of a policy in one batched vector environment.

Statistics: :func:`baselines.stats.summarise` against the base (median ITAE* with a
bootstrap 95 % CI, paired median ratio with CI, paired win rate, sign test).

**One rule for everyone** (the analytic laws' chattering rule, :func:`baselines.tuning.
chatter_budget`): every agent and its base alone are also run on *every* fault-free
episode of the test split on all three paths (no fault: the fault-free, noise and
uncertainty families, 54 episodes), and an agent is **admissible** iff its mean |Δτ| per
period (:mod:`baselines.rl.scoring`) stays within the episode's budget on each of them.
The ranking table lists the admissible agents by ratio, the inadmissible ones apart;
``vs base`` = max over those episodes of chatter / max(budget, the base's own chatter),
i.e. whether the residual adds chattering where the base alone already exceeds the budget.

Written: ``leaderboard.md`` (the ranking, then one table per agent), ``records.json``
(every episode, with the RMS of the agent's residual and its chatter and budget),
``admissibility.json`` (per agent and base: episodes judged, worst ratio, median and max
chatter, the flag) and ``learning_curves.png`` (each run's validation curve,
:func:`baselines.rl.curves.plot_curves`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from baselines.engine.policies import deployed_env_kwargs
from baselines.engine.records import EpisodeRecord
from baselines.rl.curves import plot_curves
from baselines.rl.policies import load_policy
from baselines.rl.scoring import admissibility, fault_free, score_episodes
from baselines.stats import format_number, leaderboard_markdown, summarise
from schonflies_env.envs.residual import BaseAlone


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
    """One deterministic episode of ``policy`` per suite episode (all on one path):
    :func:`baselines.rl.scoring.score_episodes` (ITAE*, ITAE, ITASE, IASE, lost, t_end,
    residual RMS, chatter and its budget)."""
    return score_episodes(policy, base, env_kwargs, episodes)


DEPLOY_OVERRIDE: dict[str, Any] = {}
"""``--deploy KEY=VALUE``: deployment kwargs over every agent's own (a what-if, e.g. another
residual_filter)."""


def run_env_kwargs(meta: dict[str, Any], deploy: dict[str, Any] | None = None
                   ) -> dict[str, Any]:
    """The agent's environment as deployed: the engine's loader's
    (:func:`baselines.engine.policies.deployed_env_kwargs`: its env_kwargs with the config's,
    then, for an agent shipped before the key existed, run.json's ``deploy_env_kwargs`` over
    them), and ``deploy`` (default ``--deploy``'s) over those."""
    kw = {**deployed_env_kwargs(meta), **(DEPLOY_OVERRIDE if deploy is None else deploy)}
    return {k: v for k, v in kw.items() if k not in ("scenario", "trajectory")}


_BASELINE_CACHE: dict[str, list[dict[str, Any]]] = {}


def _score_baseline(meta: dict[str, Any], env_kwargs: dict[str, Any],
                    episodes: list[Any]) -> list[dict[str, Any]]:
    """:func:`score_episodes` of an agent's baseline, computed once per baseline,
    environment and episodes within a process (the seeds of one base share it).  The zero
    residual passes any low pass unchanged (f stays 0), so ``residual_filter`` is not
    part of the key."""
    kw = {k: v for k, v in env_kwargs.items() if k != "residual_filter"}
    key = json.dumps([meta["algo"] == "bc", meta.get("expert"), meta["base"], kw,
                      [e.id for e in episodes]], sort_keys=True, default=str)
    if key not in _BASELINE_CACHE:
        _BASELINE_CACHE[key] = score_episodes(baseline_of(meta)[1], meta["base"], env_kwargs,
                                              episodes)
    return _BASELINE_CACHE[key]


def baseline_name(meta: dict[str, Any]) -> str:
    """The records' name of what an agent is compared with (:func:`baseline_of`)."""
    return f"{meta['expert']} (expert)" if meta["algo"] == "bc" else f"{meta['base']} alone"


def baseline_of(meta: dict[str, Any]) -> tuple[str, Any]:
    """(name, policy) an agent is compared with: its base alone (the zero residual on the
    agent's own environment) or, for a behaviour-cloning run, the law it cloned."""
    if meta["algo"] == "bc":
        from controllers.registry import make_controller

        # the expert as it was cloned: its gains pinned in the run (``expert_gains``)
        return baseline_name(meta), make_controller(meta["expert"],
                                                    **meta.get("expert_gains", {}))
    return baseline_name(meta), BaseAlone()


def admissibility_of_run(run: Path, which: str = "final", per_path: int | None = None
                         ) -> dict[str, Any]:
    """The chattering rule on the agent of ``run`` and on its base alone, over every
    fault-free episode of the test split on the three paths (module docstring;
    ``per_path``: an evenly spread subset of that many per path, for quick checks)."""
    from baselines.suites.benchmark import PATHS, load_suite

    meta = json.loads((run / "run.json").read_text())
    env_kwargs = run_env_kwargs(meta)
    policy = load_policy(run, which)
    suite = load_suite()
    out: dict[str, Any] = {}
    per: dict[str, list[dict[str, Any]]] = {"agent": [], "base": []}
    for path in PATHS:
        eps = fault_free(suite.select(split="test", track="recoverable", path=path))
        if per_path is not None and per_path < len(eps):
            eps = [eps[i] for i in np.unique(np.linspace(0, len(eps) - 1, per_path)
                                             .round().astype(int))]
        per["base"] += _score_baseline(meta, env_kwargs, eps)
        per["agent"] += score_episodes(policy, meta["base"], env_kwargs, eps)
    for key, recs in per.items():
        out[key] = admissibility([r["chatter"] for r in recs],
                                 [r["chatter_budget"] for r in recs])
    out["vs_base"] = float(max(a["chatter"] / max(a["chatter_budget"], b["chatter"])
                               for a, b in zip(per["agent"], per["base"], strict=True)))
    return out


def score_run(run: Path, which: str, episodes_n: int | None,
              deploy: dict[str, Any] | None = None, all_paths: bool = False
              ) -> tuple[str, list[EpisodeRecord], list[dict[str, Any]]]:
    """Records of the base alone and of the agent of ``run`` (``which``: final | best), and
    per record the RMS of the deterministic residual over the episode (its unit: N m for
    the torque injection, rad/s² for the acceleration one; 0 for the base alone).
    ``deploy``: env kwargs over the agent's own for both (default ``--deploy``'s), e.g.
    ``{"fidelity": "worn"}``: the agent and its base on another plant.  ``all_paths``: the
    test episodes of every reference path (``episodes_n`` per path), not only the agent's
    training path."""
    meta = json.loads((run / "run.json").read_text())
    algo, base = meta["algo"], meta["base"]
    sec = meta["config"]
    env_kwargs = run_env_kwargs(meta, deploy)
    from baselines.suites.benchmark import PATHS

    paths = sorted(PATHS) if all_paths else [str(sec.get("suite_path", "paper"))]
    per_path = [test_episodes(p, episodes_n) for p in paths]  # score_episodes: one path each
    eps = [e for part in per_path for e in part]
    model = load_policy(run, which)
    base_name = baseline_of(meta)[0]
    agent_name = (f"{meta['expert']} cloned ({run.name})" if algo == "bc" else
                  f"{base} + {algo} ({run.name}, {which})")
    records, residual = [], []
    scored_base = [r for part in per_path for r in _score_baseline(meta, env_kwargs, part)]
    scored_agent = [r for part in per_path for r in run_batch(model, base, env_kwargs, part)]
    for name, scored in ((base_name, scored_base), (agent_name, scored_agent)):
        for e, r in zip(eps, scored, strict=True):
            records.append(EpisodeRecord(
                policy=name, scenario=e.id, track="recoverable", itae_star=r["itae_charged"],
                lost=r["lost"], lost_at=r["t_end"] if r["lost"] else None, itae=r["ITAE"],
                itase=r["ITASE"], iase=r["IASE"], chatter=r["chatter"],
                chatter_budget=r["chatter_budget"], policy_kind="residual", split=e.split,
                family=e.family, kind=e.kind, path=e.path, seed=int(e.seed)))
            residual.append({k: r[k] for k in ("residual_rms", "residual_unit", "chatter",
                                               "chatter_budget")})
    return base_name, records, residual


def _finite(obj: Any) -> Any:
    """NaN and infinities as null (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return None if isinstance(obj, float) and not math.isfinite(obj) else obj


def _adm_text(a: dict[str, Any] | None) -> str:
    if a is None:
        return ""
    g = a["agent"]
    return (f"; chatter median {format_number(g['median_chatter'])} max "
            f"{format_number(g['max_chatter'])} N m, worst/budget "
            f"{format_number(g['max_ratio'])} (base {format_number(a['base']['max_ratio'])}), "
            f"admissible {g['admissible']}")


def _ranking_row(name: str, ps: Any, lost_base: int, a: dict[str, Any] | None
                 ) -> dict[str, Any]:
    c = ps.comparison
    r = c.median_ratio
    return {"agent": name, "ratio": r.estimate, "low": r.low, "high": r.high,
            "wins": c.wins, "losses": c.losses, "n": c.n_pairs, "lost": ps.n_lost,
            "lost_base": lost_base, "adm": a}


def ranking_markdown(rows: list[dict[str, Any]]) -> str:
    """The ranking: admissible agents by median ratio to their base, then (apart) the
    inadmissible ones and those not judged."""
    head = ("| rank | agent | ratio to base [95 % CI] | W/L | lost: base → agent | chatter "
            "median / max [N m] | worst / budget (base's) | vs base | admissible |\n"
            "|---:|---|---|---|---|---|---|---|---|\n")

    def line(i: int | str, r: dict[str, Any]) -> str:
        a = r["adm"]
        f = format_number
        ch = (f"{f(a['agent']['median_chatter'])} / {f(a['agent']['max_chatter'])}"
              if a else "–")
        worst = f"{f(a['agent']['max_ratio'])} ({f(a['base']['max_ratio'])})" if a else "–"
        flag = ("yes" if a["agent"]["admissible"] else "**no**") if a else "not judged"
        return (f"| {i} | {r['agent']} | {f(r['ratio'])} [{f(r['low'])}, {f(r['high'])}] | "
                f"{r['wins']}/{r['losses']} of {r['n']} | {r['lost_base']} → {r['lost']} | "
                f"{ch} | {worst} | {f(a['vs_base']) if a else '–'} | {flag} |\n")

    ok = sorted((r for r in rows if r["adm"] and r["adm"]["agent"]["admissible"]),
                key=lambda r: r["ratio"])
    rest = sorted((r for r in rows if r not in ok), key=lambda r: r["ratio"])
    md = "## Ranking (admissible agents first; the chattering rule of the analytic laws)\n\n"
    md += head + "".join(line(i + 1, r) for i, r in enumerate(ok))
    if rest:
        md += "\n### Inadmissible or not judged (ranked apart)\n\n" + head
        md += "".join(line("–", r) for r in rest)
    return md


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--agents", nargs="+", type=Path, required=True,
                    help="run directories (loading one unpickles its model, which executes "
                    "code: score only what you trust; a shipped run is checked against its "
                    "folder's index.json)")
    ap.add_argument("--which", choices=("final", "best"), default="final")
    ap.add_argument("--n", type=int, default=60,
                    help="test episodes per path (evenly spread subset; 0: all)")
    ap.add_argument("--all-paths", action="store_true",
                    help="the test split of all three reference paths, not only the agent's "
                         "training path")
    ap.add_argument("--out", type=Path, default=Path("results") / "rl_suite")
    ap.add_argument("--no-admissibility", action="store_true",
                    help="skip the fault-free episodes of the chattering rule")
    ap.add_argument("--fault-free-per-path", type=int, default=None, metavar="K",
                    help="judge the chattering on K fault-free test episodes per path "
                         "(None: all 18; a smaller K is a quick check, not the rule)")
    ap.add_argument("--deploy", nargs="*", default=[], metavar="KEY=VALUE",
                    help="deployment env kwargs over every agent's (values parsed as YAML)")
    args = ap.parse_args(argv)
    import yaml

    DEPLOY_OVERRIDE.clear()
    for item in args.deploy:
        key, sep, val = item.partition("=")
        if not sep or not key:
            ap.error(f"--deploy expects key=value, got {item!r}")
        DEPLOY_OVERRIDE[key] = yaml.safe_load(val)
    args.out.mkdir(parents=True, exist_ok=True)
    md, allrec, rows, adm = [], [], [], {}
    for run in args.agents:
        base_name, recs, residual = score_run(run, args.which, args.n or None,
                                              all_paths=args.all_paths)
        allrec += [r.to_dict() | x | {"run": str(run)}
                   for r, x in zip(recs, residual, strict=True)]
        s = summarise(recs, base_name)
        md.append(f"## {run.name}\n\n{leaderboard_markdown(s)}\n")
        if not args.no_admissibility:
            adm[run.name] = admissibility_of_run(run, args.which, args.fault_free_per_path)
        for ps in s.policies:
            if ps.comparison is not None:
                c = ps.comparison
                r = c.median_ratio
                lost_base = next(p.n_lost for p in s.policies if p.policy == base_name)
                rows.append(_ranking_row(run.name, ps, lost_base, adm.get(run.name)))
                print(f"{run.name}: n={ps.n} lost {ps.n_lost} (base {lost_base}), "
                      f"median ratio {format_number(r.estimate)} [{format_number(r.low)}, "
                      f"{format_number(r.high)}], wins {c.wins}/{c.n_pairs} losses "
                      f"{c.losses}" + _adm_text(adm.get(run.name)), flush=True)
    (args.out / "leaderboard.md").write_text(ranking_markdown(rows) + "\n" + "\n".join(md))
    (args.out / "admissibility.json").write_text(json.dumps(_finite(adm), indent=1) + "\n")
    (args.out / "records.json").write_text(json.dumps(_finite(allrec), indent=1) + "\n")
    runs = [r for r in args.agents if (r / "evaluations.csv").is_file()]
    if runs:
        plot_curves(runs, args.out / "learning_curves.png")
    print(f"wrote {args.out / 'leaderboard.md'}" + (" and learning_curves.png" if runs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
