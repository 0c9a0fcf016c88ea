"""The RL benchmark table in RL Zoo's style, from RL leaderboard outputs and their runs.

    python -m baselines.rl.table --leaderboards results/rl_suite --out results/rl_table
    python -m baselines.rl.table --leaderboards results/rl_suite \\
        --runs baselines/rl/trained/*/ baselines/rl/retired/*/ --out results/rl_table \\
        --docs docs/rl.md

Inputs: one or more output folders of ``python -m baselines.rl.leaderboard`` (its
``records.json``: every episode of each agent and of its base alone, each record naming its
``run``; its ``admissibility.json``: the chattering rule per run), and the run directories
(``run.json``: algorithm, base, seed, steps and the training segments' CPU and wall
seconds; ``evaluations.csv``: the validation curve).  ``--runs`` defaults to the run paths
the records name; a run is matched to the records by its folder's name.

Written into ``--out``: ``rl_table.md`` and ``rl_table.json`` (the rows below),
``rl_curves.png`` (per algorithm and base: every seed's validation ratio to its base thin,
the median thick, :func:`baselines.rl.curves.plot_seed_curves`), and with ``--docs`` the
Markdown between the markers ``<!-- BEGIN rl-table (baselines.rl.table) -->`` and
``<!-- END rl-table -->`` of that file (:func:`baselines.engine.docblocks.write_blocks`).

* Per run (:func:`baselines.stats.runs.run_rows`): algorithm, base, seed, environment steps
  (a behaviour-cloning run: samples), CPU seconds per million steps (the training
  process's CPU time; wall seconds beside it), the paired median ratio ITAE*(agent) /
  ITAE*(its base alone) on the recoverable episodes with its 95 % bootstrap CI, the
  admissibility flag and "beats its base" (the CI's upper bound below 1).
* Per (algorithm, base) over the seeds (:func:`baselines.stats.runs.group_rows`): the IQM
  of the normalised score ITAE*(base) / ITAE*(agent) (runs = seeds, tasks = episodes)
  with rliable's stratified bootstrap 95 % CI, and the probability of improvement over
  PPO on the same base.

Bad input (a leaderboard folder without records, a run without ``run.json``, an agent of
the records without its run directory) is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.engine.docblocks import write_blocks
from baselines.rl.leaderboard import baseline_name
from baselines.stats import runs as runstats
from baselines.stats.runs import AgentRun

SOURCE = "baselines.rl.table"
"""The command named in the docs block's marker."""
TAG = "rl-table"
"""The docs block's tag."""


class TableInputError(ValueError):
    """An input the table cannot be made from (the CLI prints it on one line, exit 2)."""


def read_leaderboard(folder: Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """(records, admissibility) of a leaderboard output folder; the admissibility is empty
    when the leaderboard ran with ``--no-admissibility``."""
    path = folder / "records.json"
    if not path.is_file():
        raise TableInputError(f"{folder}: no records.json (not an output folder of "
                              "python -m baselines.rl.leaderboard)")
    try:
        records = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise TableInputError(f"{path}: not JSON ({exc})") from exc
    if not isinstance(records, list) or not records:
        raise TableInputError(f"{path}: no records")
    if any("run" not in r or "policy" not in r for r in records):
        raise TableInputError(f"{path}: a record without its 'run' or 'policy' (not written "
                              "by baselines.rl.leaderboard)")
    adm_path = folder / "admissibility.json"
    adm = json.loads(adm_path.read_text()) if adm_path.is_file() else {}
    return records, adm


def read_meta(run: Path) -> dict[str, Any]:
    """A run directory's ``run.json``."""
    path = run / "run.json"
    if not path.is_file():
        raise TableInputError(f"{run}: no run.json (not a train.py run directory)")
    return json.loads(path.read_text())


def match_runs(records: Sequence[dict[str, Any]], runs: Sequence[Path] | None
               ) -> dict[str, Path]:
    """records' ``run`` -> its run directory: by folder name among ``runs`` (default: the
    paths the records name); an agent without one is an error."""
    named = sorted({r["run"] for r in records})
    if runs is None:
        runs = [Path(n) for n in named]
    by_name: dict[str, Path] = {}
    for run in runs:
        if run.name in by_name and by_name[run.name].resolve() != run.resolve():
            raise TableInputError(f"two run directories named {run.name!r}: "
                                  f"{by_name[run.name]} and {run}")
        by_name[run.name] = run
    missing = [n for n in named if Path(n).name not in by_name
               or not by_name[Path(n).name].is_dir()]
    if missing:
        raise TableInputError(f"agent run(s) {missing} of the records have no run directory "
                              "(pass them with --runs)")
    return {n: by_name[Path(n).name] for n in named}


def agents_of(folder: Path, records: list[dict[str, Any]], adm: dict[str, Any],
              runs: Sequence[Path] | None
              ) -> tuple[list[AgentRun], list[dict[str, Any]], dict[str, str]]:
    """The agents of one leaderboard folder, its records with each record's ``run`` made
    unique across folders (``FOLDER::RUN``: a run scored in two folders is two rows), and
    agent -> its run directory."""
    dirs = match_runs(records, runs)
    out, recs, where = [], [], {}
    for name, run in dirs.items():
        meta = read_meta(run)
        key = f"{folder}::{name}"
        mine = [dict(r, run=key) for r in records if r["run"] == name]
        base = baseline_name(meta)
        others = sorted({r["policy"] for r in mine} - {base})
        if len(others) != 1:
            raise TableInputError(f"{folder}: run {name} has policies {others} besides its "
                                  f"base {base!r} (one agent expected)")
        cost = runstats.training_cost(meta)
        pinned = (meta.get("env_kwargs") or {}).get("base_gains")  # two gain sets: two groups
        flag = (adm.get(run.name) or {}).get("agent", {}).get("admissible")
        out.append(AgentRun(policy=others[0], base=base, algo=str(meta["algo"]),
                            base_label=runstats.base_label(str(meta["base"]), pinned),
                            seed=meta.get("seed"), steps=cost["steps"],
                            model_steps=(meta.get("shipped_model") or {}).get("timesteps"),
                            cpu_s=cost["cpu_s"],
                            wall_s=cost["wall_s"], admissible=flag, run=key))
        recs += mine
        where[others[0]] = str(run)
    return out, recs, where


def build(leaderboards: Sequence[Path], runs: Sequence[Path] | None, *, seed: int = 0,
          n_resamples: int = 9999, reps: int = 2000) -> dict[str, Any]:
    """Every row of the table (module docstring) and what it was made from, JSON-ready."""
    agents: list[AgentRun] = []
    records: list[dict[str, Any]] = []
    dirs: dict[str, str] = {}
    for folder in leaderboards:
        recs, adm = read_leaderboard(folder)
        a, r, d = agents_of(folder, recs, adm, runs)
        agents += a
        records += r
        dirs.update(d)
    agents.sort(key=lambda a: (a.algo, a.base_label, a.seed is None, a.seed or 0, a.policy))
    return {"leaderboards": [str(f) for f in leaderboards], "seed": seed,
            "n_resamples": n_resamples, "rliable_reps": reps,
            "runs": runstats.run_rows(agents, records, seed=seed, n_resamples=n_resamples),
            "groups": runstats.group_rows(agents, records, seed=seed, reps=reps),
            "run_dirs": dirs}


def markdown(table: dict[str, Any]) -> str:
    """The table as Markdown: its provenance line, the per-run and the aggregate tables."""
    n = sorted({r["n"] for r in table["runs"]})
    return (f"Generated by `python -m baselines.rl.table` from "
            f"{', '.join(f'`{f}`' for f in table['leaderboards'])} ({'/'.join(map(str, n))} "
            f"paired recoverable episodes per run; bootstrap seed {table['seed']}, "
            f"{table['n_resamples']} resamples; rliable {table['rliable_reps']} "
            "replications).\n\n"
            "Per run: CPU-s = the training process's CPU seconds per 10^6 environment "
            "steps (wall seconds in parentheses); ratio = median ITAE*(agent) / median "
            "ITAE*(its base alone), paired, 95 % percentile bootstrap; it beats its base "
            "when the CI's upper bound is below 1.\n\n"
            + runstats.run_table_markdown(table["runs"])
            + "\nPer algorithm and base, over seeds (rliable): normalised score = "
            "ITAE*(base) / ITAE*(agent) per (seed, episode), higher is better, 1 = the "
            "base; IQM with the stratified bootstrap 95 % CI (seeds resampled within each "
            "episode); P(improvement) over PPO on the same base on the episodes both "
            "have.\n\n" + runstats.group_table_markdown(table["groups"]))


def curves_figure(table: dict[str, Any], path: Path) -> bool:
    """``rl_curves.png``: the runs' validation curves grouped by algorithm and base
    (whether any run had a curve)."""
    from baselines.rl.curves import plot_seed_curves

    groups: dict[str, list[dict[str, Any]]] = {}
    for row in table["runs"]:
        run = runstats.read_run(Path(table["run_dirs"][row["policy"]]))
        if run is not None:
            groups.setdefault(f"{row['algo'].upper()} on {row['base_label']}", []).append(run)
    if groups:
        plot_seed_curves(groups, path)
    return bool(groups)


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--leaderboards", nargs="+", type=Path, required=True,
                    help="output folders of python -m baselines.rl.leaderboard")
    ap.add_argument("--runs", nargs="+", type=Path, default=None,
                    help="the agents' run directories (default: the paths the records name)")
    ap.add_argument("--out", type=Path, default=Path("results") / "rl_table")
    ap.add_argument("--docs", type=Path, default=None,
                    help="a Markdown file to write the table into, between its markers")
    ap.add_argument("--seed", type=int, default=0, help="seed of every bootstrap")
    ap.add_argument("--n-resamples", type=int, default=9999,
                    help="bootstrap resamples of each ratio CI (the leaderboard's)")
    ap.add_argument("--reps", type=int, default=2000,
                    help="rliable's stratified-bootstrap replications of each IQM CI")
    args = ap.parse_args(argv)
    try:
        table = build(args.leaderboards, args.runs, seed=args.seed,
                      n_resamples=args.n_resamples, reps=args.reps)
    except TableInputError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    md = markdown(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "rl_table.md").write_text(md)
    (args.out / "rl_table.json").write_text(json.dumps(table, indent=1) + "\n")
    drawn = curves_figure(table, args.out / "rl_curves.png")
    print(md)
    print(f"wrote {args.out / 'rl_table.md'}, rl_table.json" + (", rl_curves.png" if drawn
                                                                  else ""))
    if args.docs is not None:
        changed = write_blocks(args.docs, {TAG: md.rstrip("\n")}, SOURCE)
        print(f"{args.docs}: block {TAG} " + ("written" if changed else "unchanged"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
