"""Copy a ``train.py`` run into the repository as a shipped agent, slimmed for evaluation.

    python -m baselines.rl.ship runs/ppo_anfitsm_s0 baselines/rl/trained/ppo_anfitsm_s0

Writes ``model.zip`` (the final model with its optimizers' state cleared: Adam keeps two
moment buffers per weight, two thirds of a PPO file; actions are unchanged, and training
resumed from a shipped model restarts those moments), ``run.json`` (plus ``shipped_from``,
the run's directory name; a config file given by an absolute path keeps only its name) and
``evaluations.csv`` (the validation curve).  ``--deploy KEY=VALUE ...`` records
``deploy_env_kwargs`` in run.json (how the agent is deployed, e.g.
``residual_filter=0.2``; for a run trained before its config had the key), with
``deploy_added_at_ship: true``.  ``--which best`` ships the run's ``best_model.zip`` (the
checkpoint of the lowest mean charged ITAE on the validation scenarios, saved by train.py's
evaluation callback: selected on validation, never on test) and records which in
``run.json`` (``shipped_model``); shipping a shipped agent onto itself only rewrites its
run.json.  The result is a run directory like any other:
``python -m baselines.rl.leaderboard --agents baselines/rl/trained/*/`` scores it.  Ship into
``trained/`` only an agent that beats its base and is admissible, then record its numbers in
``baselines.rl.shelf`` (``python -m baselines.rl.shelf --check`` refuses one without).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path

import torch

from baselines.engine.integrity import INDEX, write_index
from baselines.rl.agents import ALGOS


def clear_optimizer_state(model) -> int:
    """Empty the state of every optimizer the model holds (its policy's modules and the
    algorithm's own, e.g. SAC's entropy optimizer); returns how many were cleared."""
    seen: dict[int, torch.optim.Optimizer] = {}
    holders = [model, *model.policy.modules()]
    for h in holders:
        for v in vars(h).values():
            if isinstance(v, torch.optim.Optimizer):
                seen[id(v)] = v
    for opt in seen.values():
        opt.state.clear()
    return len(seen)


def best_step(run: Path) -> int:
    """The timestep of the validation's best evaluation (what ``best_model.zip`` holds)."""
    with (run / "evaluations.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{run}: evaluations.csv has no evaluation")
    return int(min(rows, key=lambda r: float(r["mean_itae_charged"]))["timesteps"])


def ship(run: Path, out: Path, deploy: dict | None = None, which: str = "final") -> Path:
    """Write the slimmed agent of ``run`` to ``out`` (created); returns the model path.
    ``deploy``: env kwargs of the deployed agent recorded in run.json; ``which``: "final"
    (model.zip) or "best" (best_model.zip; module docstring)."""
    if which not in ("final", "best"):
        raise ValueError(f"which must be 'final' or 'best', got {which!r}")
    meta = json.loads((run / "run.json").read_text())
    source = "best_model.zip" if which == "best" else "model.zip"
    in_place = out.exists() and out.resolve() == run.resolve()
    if meta["algo"] == "bc" and not in_place:  # a behaviour-cloning run: already small
        out.mkdir(parents=True, exist_ok=True)
        for name in ("model.pt", "losses.csv"):
            shutil.copyfile(run / name, out / name)
    elif not in_place:
        model = ALGOS[meta["algo"]].load(run / source, device="cpu")
        clear_optimizer_state(model)
        out.mkdir(parents=True, exist_ok=True)
        model.save(out / "model.zip")
        if (run / "evaluations.csv").exists():
            shutil.copyfile(run / "evaluations.csv", out / "evaluations.csv")
    # run.json as it was, but a config file outside the repository keeps only its name (the
    # whole section it held is in "config")
    cf = Path(str(meta.get("config_file", "")))
    if cf.is_absolute():
        meta["config_file"] = cf.name
    if not in_place:
        meta["shipped_from"] = run.name
        if which == "best":
            meta["shipped_model"] = {
                "file": source, "timesteps": best_step(run),
                "selected_by": "the lowest mean charged ITAE on the validation scenarios "
                               "(train.py's evaluation callback)"}
    if deploy:
        meta["deploy_env_kwargs"] = {**(meta.get("deploy_env_kwargs") or {}), **deploy}
        meta["deploy_added_at_ship"] = True
    (out / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
    if (out.parent / INDEX).is_file():  # shipped into a folder of shipped runs: re-index it
        write_index(out.parent)
    return out / ("model.pt" if meta["algo"] == "bc" else "model.zip")


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, nargs="?", help="a train.py run directory")
    ap.add_argument("out", type=Path, nargs="?", help="the shipped agent's directory")
    ap.add_argument("--deploy", nargs="*", default=[], metavar="KEY=VALUE",
                    help="deploy_env_kwargs to record (values parsed as YAML)")
    ap.add_argument("--which", choices=("final", "best"), default="final",
                    help="the final model or the validation's best checkpoint (best_model.zip)")
    ap.add_argument("--index", type=Path, default=None, metavar="FOLDER",
                    help="only (re)write FOLDER/index.json, the SHA-256 of every file of the "
                    "shipped runs in it, which the loaders verify (baselines.engine.integrity)")
    args = ap.parse_args(argv)
    if args.index is not None:
        if not args.index.is_dir():
            ap.error(f"--index: {args.index} is not a folder")
        print(f"wrote {write_index(args.index)}")
        return 0
    if args.run is None or args.out is None:
        ap.error("give RUN and OUT (or --index FOLDER)")
    if not (args.run / "run.json").exists() or not any(
            (args.run / m).exists() for m in ("model.zip", "model.pt")):
        print(f"error: {args.run} is not a finished train.py run (run.json, model.zip)",
              file=sys.stderr)
        return 2
    import yaml

    deploy = {}
    for item in args.deploy:
        key, sep, val = item.partition("=")
        if not sep or not key:
            print(f"error: --deploy expects key=value, got {item!r}", file=sys.stderr)
            return 2
        deploy[key] = yaml.safe_load(val)
    if args.which == "best" and not (args.run / "best_model.zip").is_file():
        print(f"error: {args.run} has no best_model.zip (--which best)", file=sys.stderr)
        return 2
    path = ship(args.run, args.out, deploy, args.which)
    before = next((args.run / m).stat().st_size for m in ("model.zip", "model.pt")
                  if (args.run / m).exists())
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB, was {before / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
