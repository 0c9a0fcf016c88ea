"""Train a residual RL agent on SchonfliesFTC-v0 with Stable-Baselines3 (CPU).

    python train.py --algo sac --base ctc --timesteps 200000 --seed 0 --out runs/sac_ctc_s0
    python train.py --algo sac --base ctc --out runs/sac_ctc_s0 --resume   # after a kill

The agent adds α · a_RL to the base controller's command every ``agent_period`` control
periods (``schonflies_env.envs.residual``); ``--base none`` trains a torque agent instead.
Hyperparameters come from a YAML file in the style of rl-baselines3-zoo
(``baselines/rl/configs/residual.yml``: one section per algorithm with ``n_timesteps``, ``policy``,
``policy_kwargs``, ``learning_rate``, ..., ``env_kwargs``), command-line flags override
a few of them.

Training uses random scenarios (faults of the taxonomy, uncertainty, noise) drawn by the
environment from its seeded ``np_random``; evaluation during training runs the
validation scenarios of :mod:`baselines.suites.heldout` (never the held-out test suite) and logs
their mean ITAE.  Written to ``--out``:

* ``model.zip`` — the final agent; ``best_model.zip`` — the best on validation
  (lowest mean ITAE with the termination charge, the untrained agent = its base included);
* ``run.json`` — algo, base, seed, timesteps, hyperparameters, env kwargs, git commit,
  wall and CPU time of every segment (a resumed run appends one);
* ``evaluations.csv`` — the validation curve; ``logs/progress.csv`` — SB3's logger;
* ``checkpoints/`` — model + replay buffer every ``checkpoint_freq`` steps, what
  ``--resume`` restarts from (the newest checkpoint whose files load).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import Logger, make_output_format
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack, VecMonitor

from baselines.rl import sweep
from baselines.rl.agents import (
    ALGOS,
    OFF_POLICY,
    FrameStacked,
    env_kwargs_from_config,
    make_env,
)
from baselines.rl.rewards import (
    NORMALISATIONS,
    PlantWeights,
    ScenarioRewardScale,
    WeightOf,
    base_itae,
    weights_of,
)
from baselines.suites.heldout import VALIDATION_SEED0, check_training_seed, validation_suite
from controllers import registry
from schonflies_env import ENV_ID
from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv
from schonflies_env.sim.families import ScenarioPool

DEFAULT_CONFIG = Path(__file__).resolve().parent / "configs" / "residual.yml"
CODE_PATHS = ("train.py", "configs", "baselines", "schonflies_env", "controllers")

# Keys of a config section that are not SB3 constructor arguments.
_RUN_KEYS = ("n_timesteps", "policy", "n_envs", "env_kwargs", "eval_freq", "eval_scenarios",
             "checkpoint_freq", "residual_init", "per_base", "reward_normalisation",
             "suite_path", "frame_stack", "deploy_env_kwargs", "train_fidelity")
SUITE_TRAIN = "suite-train-recoverable"
"""The training scenario spec of the benchmark suite: the recoverable track of suite v1's
train split on one path (``suite_path``, default ``paper``); validation then runs that
path's recoverable validation split (baselines/suites/benchmark.py: disjoint seeds)."""
TRAIN_SCENARIOS = ("random", SUITE_TRAIN)
_ACTIVATIONS = {"relu": th.nn.ReLU, "tanh": th.nn.Tanh, "elu": th.nn.ELU,
                "leaky_relu": th.nn.LeakyReLU}


# --------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------
def load_config(path: str | Path, algo: str, base: str | None = None) -> dict[str, Any]:
    """The ``algo`` section of a YAML config (rl-baselines3-zoo layout), with the
    section's ``per_base[base]`` entries merged over it (mappings such as ``env_kwargs``
    and ``policy_kwargs`` key by key).

    :raises ValueError: missing file or section, or a section without n_timesteps/policy.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config file {p} does not exist")
    with p.open() as fh:
        doc = yaml.safe_load(fh)
    if not isinstance(doc, dict) or algo not in doc:
        raise ValueError(f"{p} has no section {algo!r} (sections: "
                         f"{sorted(doc) if isinstance(doc, dict) else []})")
    sec = dict(doc[algo])
    for key in ("n_timesteps", "policy"):
        if key not in sec:
            raise ValueError(f"{p}: section {algo!r} needs {key!r}")
    over = (sec.pop("per_base", None) or {}).get(base, {}) if base is not None else {}
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(sec.get(key), dict):
            sec[key] = {**sec[key], **val}  # env_kwargs, policy_kwargs: key by key
        else:
            sec[key] = val
    return sec


def _import(spec: str) -> Any:
    """``"package.module:Name"`` -> the object."""
    mod, _, name = spec.partition(":")
    if not name:
        raise ValueError(f"expected 'module:Name', got {spec!r}")
    try:
        module = __import__(mod, fromlist=[name])
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot import {spec!r}: {exc}") from None


def policy_kwargs_from_config(pk: dict[str, Any] | None) -> dict[str, Any]:
    """YAML policy_kwargs -> SB3 policy_kwargs (class paths and activation names resolved)."""
    out = dict(pk or {})
    if "features_extractor_class" in out and isinstance(out["features_extractor_class"], str):
        out["features_extractor_class"] = _import(out["features_extractor_class"])
    act = out.get("activation_fn")
    if isinstance(act, str):
        if act.lower() not in _ACTIVATIONS:
            raise ValueError(f"unknown activation_fn {act!r}; known: {sorted(_ACTIVATIONS)}")
        out["activation_fn"] = _ACTIVATIONS[act.lower()]
    return out


def _parse_overrides(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--env-kwargs expects key=value, got {item!r}")
        out[key] = yaml.safe_load(val)
    return out


def git_commit() -> dict[str, Any]:
    """HEAD of the repository holding this file, and whether the code a run depends on
    (tracked files, and untracked files of the code directories) differs from it."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                              text=True, check=True).stdout.strip()
        tracked = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                 cwd=here, capture_output=True, text=True, check=True).stdout
        code = subprocess.run(["git", "status", "--porcelain", "--", *CODE_PATHS], cwd=here,
                              capture_output=True, text=True, check=True).stdout
        return {"commit": head, "dirty": bool(tracked.strip() or code.strip())}
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, type):
        return f"{obj.__module__}:{obj.__qualname__}"
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    if isinstance(obj, np.generic):
        return obj.item()
    return repr(obj)


# --------------------------------------------------------------------------------------
# environments and model
# --------------------------------------------------------------------------------------
def suite_scenarios(split: str, path: str = "paper") -> list[Any]:
    """Recoverable episodes of suite v1's ``split`` on ``path`` (SuiteEpisode objects)."""
    from baselines.suites.benchmark import PATHS, load_suite

    if path not in PATHS:
        raise ValueError(f"suite_path must be one of {sorted(PATHS)}, got {path!r}")
    return load_suite().select(split=split, track="recoverable", path=path)


def suite_entries(episodes: list[Any], n: int) -> list[Any]:
    """``n`` episodes spread evenly over the list (it is ordered by family), for the
    evaluation callback."""
    idx = np.unique(np.linspace(0, len(episodes) - 1, min(n, len(episodes))).round().astype(int))
    return [episodes[i] for i in idx]


def make_train_env(base: str, env_kwargs: dict[str, Any], n_envs: int, seed: int,
                   weights: dict[str, float] | WeightOf | None = None,
                   frame_stack: int = 1) -> VecEnv:
    """n_envs training environments; sub-environment i is seeded with seed + i at its
    first reset and continues its stream after (baselines/suites/heldout.py: disjoint seeds);
    with ``weights`` (by scenario name, or a function of the started scenarios), rewards
    scaled per episode (:class:`baselines.rl.rewards.ScenarioRewardScale`); with
    ``frame_stack`` = n > 1 the agent observes its last n observations (VecFrameStack;
    scored through :class:`baselines.rl.agents.FrameStacked`)."""
    kw = env_kwargs_from_config(env_kwargs)
    venv: VecEnv = SchonfliesSB3VecEnv(num_envs=n_envs, base=base, **kw)
    if weights is not None:
        venv = ScenarioRewardScale(venv, weights)
    if frame_stack > 1:
        venv = VecFrameStack(venv, frame_stack)
    venv = VecMonitor(venv)
    venv.seed(seed)
    return venv


def make_logger(out: Path, tensorboard: Path | None, run_name: str) -> Logger:
    """SB3's logger: CSV in ``out/logs``, and TensorBoard event files in
    ``tensorboard/run_name`` if asked for."""
    formats = [make_output_format("csv", str(out / "logs"))]
    if tensorboard is not None:
        formats.append(make_output_format("tensorboard", str(tensorboard / run_name)))
    return Logger(str(out / "logs"), formats)


def residual_init(model: BaseAlgorithm, algo: str, log_std: float | None) -> None:
    """Make the untrained agent's deterministic action exactly zero, so that it equals
    its base controller: the actor's last layer is zeroed (weights and bias).  For SAC
    the state-dependent log σ layer is zeroed too, with bias ``log_std`` (the initial
    exploration noise, before tanh); TQC's actor is SAC's; PPO's σ is set by
    ``policy_kwargs.log_std_init``."""
    with th.no_grad():
        if algo in ("sac", "tqc"):
            actor = model.actor
            actor.mu.weight.zero_()
            actor.mu.bias.zero_()
            if log_std is not None:
                actor.log_std.weight.zero_()
                actor.log_std.bias.fill_(float(log_std))
        elif algo == "td3":
            last = [m for m in model.actor.mu if isinstance(m, th.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.zero_()
            model.actor_target.load_state_dict(model.actor.state_dict())
        elif algo in ("ppo", "recurrentppo"):
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()


def build_model(algo: str, sec: dict[str, Any], env: VecEnv, seed: int,
                log_dir: Path, logger: Logger | None = None) -> BaseAlgorithm:
    hp = {k: v for k, v in sec.items() if k not in _RUN_KEYS}
    hp["policy_kwargs"] = policy_kwargs_from_config(hp.get("policy_kwargs"))
    if algo == "td3" and "action_noise_std" in hp:
        from stable_baselines3.common.noise import NormalActionNoise

        std = float(hp.pop("action_noise_std"))
        hp["action_noise"] = NormalActionNoise(np.zeros(4), std * np.ones(4))
    model = ALGOS[algo](sec["policy"], env, seed=seed, device="cpu", verbose=0, **hp)
    model.set_logger(logger or make_logger(log_dir, None, ""))
    ri = sec.get("residual_init", {}) or {}
    if ri.get("zero_action", True):
        residual_init(model, algo, ri.get("log_std"))
    return model


# --------------------------------------------------------------------------------------
# callbacks
# --------------------------------------------------------------------------------------
EVAL_COLUMNS = ("timesteps", "mean_itae_charged", "mean_itae_finished", "n_lost", "n",
                "per_scenario_itae_charged", "ratio_to_base", "chatter_mean",
                "chatter_max_over_budget", "per_scenario_chatter")
"""evaluations.csv: the validation curve (the first six columns as before)."""
EARLY_STOP_MIN_DELTA = 0.01
"""chosen: an evaluation improves on the best validation ratio if it is lower by more than
1 % of it (8 validation episodes: smaller steps are noise)."""


class ITAEEvalCallback(BaseCallback):
    """Every ``eval_freq`` timesteps (and before training): the deterministic policy on
    the validation scenarios, one episode each, all in one batched environment
    (:func:`baselines.rl.scoring.score_episodes`, the leaderboard's scoring).  Logs
    (SB3 logger: progress.csv, TensorBoard) ``eval/mean_itae_charged`` (with the termination
    charge), ``eval/mean_itae_finished``, ``eval/n_lost``, ``eval/ratio_to_base`` (median
    ITAE* over median ITAE* of the base alone on the same episodes, as the leaderboard),
    ``eval/chatter_mean`` (mean |Δτ| per period, N m, mean over the episodes) and
    ``eval/chatter_max_over_budget`` (worst chatter / budget over the fault-free ones;
    NaN if none); appends a row to ``evaluations.csv`` (:data:`EVAL_COLUMNS`) and keeps
    ``best_model.zip`` (lowest charged mean).  ``early_stop`` = P > 0: training stops
    once P evaluations in a row did not improve the best validation ratio by more than
    :data:`EARLY_STOP_MIN_DELTA` (SB3's StopTrainingOnNoModelImprovement, on the ratio).
    ``wrap``: what turns the model into the scored policy (a frame stack)."""

    def __init__(self, base: str, eval_kwargs: dict[str, Any], entries: list, eval_freq: int,
                 out: Path, verbose: int = 1, initial: bool = True, early_stop: int = 0,
                 wrap: Any = None) -> None:
        super().__init__(verbose)
        self.initial = bool(initial)
        self.base, self.eval_kwargs = base, dict(eval_kwargs)
        # on the training environment's own reference (path None: score_episodes uses the
        # eval kwargs' trajectory), whatever path the suite episode names
        self.entries = [dataclasses.replace(e, path=None) for e in entries]
        self.eval_freq = int(eval_freq)
        self.out = out
        self.csv = out / "evaluations.csv"
        self.best = np.inf
        self.best_ratio = np.inf
        self.early_stop, self.stale, self.stopped = int(early_stop), 0, False
        self.wrap = wrap
        self.last_eval = -1
        self._base_itae: np.ndarray | None = None
        if self.csv.is_file():  # resumed run: keep the history and the best so far
            with self.csv.open() as fh:
                for row in csv.DictReader(fh):
                    self.best = min(self.best, float(row["mean_itae_charged"]))
                    self.best_ratio = min(self.best_ratio,
                                          float(row.get("ratio_to_base") or "inf"))
                    self.last_eval = max(self.last_eval, int(row["timesteps"]))

    def _score(self, policy: Any) -> list[dict[str, Any]]:
        from baselines.rl.scoring import score_episodes

        return score_episodes(policy, self.base, self.eval_kwargs, self.entries)

    def _evaluate(self) -> None:
        from schonflies_env.envs.residual import BaseAlone

        t0 = time.perf_counter()
        if self._base_itae is None:
            self._base_itae = np.array([r["itae_charged"] for r in self._score(BaseAlone())])
        policy = self.model if self.wrap is None else self.wrap(self.model)
        res = self._score(policy)
        itae = np.array([r["itae_charged"] for r in res])
        chat = np.array([r["chatter"] for r in res])
        budget = np.array([r["chatter_budget"] for r in res])
        done = [r["ITAE"] for r in res if not r["lost"]]
        judged = np.isfinite(budget)
        s = {"mean_itae_charged": float(itae.mean()),
             "mean_itae_finished": float(np.mean(done)) if done else math.nan,
             "n_lost": int(sum(r["lost"] for r in res)), "n": len(res),
             "ratio_to_base": float(np.median(itae) / np.median(self._base_itae)),
             "chatter_mean": float(chat.mean()),
             "chatter_max_over_budget": float(np.max(chat[judged] / budget[judged]))
             if judged.any() else math.nan}
        for k, v in s.items():
            self.logger.record(f"eval/{k}", v)
        new = not self.csv.is_file()
        with self.csv.open("a", newline="") as fh:
            w = csv.writer(fh)
            if new:
                w.writerow(EVAL_COLUMNS)
            w.writerow([self.num_timesteps, s["mean_itae_charged"], s["mean_itae_finished"],
                        s["n_lost"], s["n"], " ".join(f"{v:.6g}" for v in itae),
                        s["ratio_to_base"], s["chatter_mean"], s["chatter_max_over_budget"],
                        " ".join(f"{v:.6g}" for v in chat)])
        if s["mean_itae_charged"] < self.best:
            self.best = s["mean_itae_charged"]
            self.model.save(self.out / "best_model.zip")
        if s["ratio_to_base"] < self.best_ratio * (1.0 - EARLY_STOP_MIN_DELTA):
            self.best_ratio, self.stale = s["ratio_to_base"], 0
        elif self.num_timesteps > 0:
            self.stale += 1
        self.last_eval = self.num_timesteps
        if self.verbose:
            print(f"[eval] t={self.num_timesteps} mean ITAE (charged) "
                  f"{s['mean_itae_charged']:.4g}, ratio to base {s['ratio_to_base']:.4g}, "
                  f"chatter {s['chatter_mean']:.4g} N m, lost {s['n_lost']}/{s['n']} "
                  f"({time.perf_counter() - t0:.1f} s)", flush=True)

    def _on_training_start(self) -> None:
        if self.last_eval < 0:
            if self.initial:
                self._evaluate()
            else:
                self.last_eval = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last_eval >= self.eval_freq:
            self._evaluate()
            if self.early_stop and self.stale >= self.early_stop:
                self.stopped = True
                self.logger.dump(self.num_timesteps)  # the last evaluation's curves
                if self.verbose:
                    print(f"[early stop] t={self.num_timesteps}: {self.stale} evaluations "
                          f"without a better validation ratio (best {self.best_ratio:.4g})",
                          flush=True)
                return False
        return True


CKPT_RE = re.compile(r"model_(\d+)_steps\.zip$")


def checkpoints(ckpt_dir: Path) -> list[tuple[int, Path, Path | None]]:
    """(steps, model zip, replay buffer or None), newest first."""
    if not ckpt_dir.is_dir():
        return []
    out = []
    for p in ckpt_dir.iterdir():
        m = CKPT_RE.search(p.name)
        if m:
            steps = int(m.group(1))
            buf = ckpt_dir / f"model_replay_buffer_{steps}_steps.pkl"
            out.append((steps, p, buf if buf.is_file() else None))
    return sorted(out, key=lambda t: -t[0])


def load_checkpoint(algo: str, ckpt_dir: Path, env: VecEnv) -> BaseAlgorithm:
    """The newest checkpoint whose model (and, off-policy, replay buffer) load; a file
    cut short by a kill is skipped in favour of the one before."""
    errors = []
    off_policy = algo in OFF_POLICY
    for steps, zp, buf in checkpoints(ckpt_dir):
        if off_policy and buf is None:
            errors.append(f"{zp.name}: no replay buffer")
            continue
        try:
            model = ALGOS[algo].load(zp, env=env, device="cpu")
            if off_policy:
                model.load_replay_buffer(buf)
        except Exception as exc:  # a truncated zip or pickle: try the previous one
            errors.append(f"{zp.name}: {type(exc).__name__}: {exc}")
            continue
        if model.num_timesteps != steps:
            errors.append(f"{zp.name}: holds {model.num_timesteps} timesteps")
            continue
        return model
    raise RuntimeError(f"--resume: no loadable checkpoint in {ckpt_dir}"
                       + (": " + "; ".join(errors) if errors else ""))


# --------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------
class UsageError(Exception):
    """A user error (bad flag, file, config or env argument): one line, exit code 2."""


USER_ERRORS = (ValueError, TypeError, OSError, KeyError, yaml.YAMLError)
"""What the set-up phase (config, run directory, environments, checkpoint) raises for bad
user input; turned into a :class:`UsageError`."""


def _positive_flags(args: argparse.Namespace) -> None:
    for flag, v in (("--timesteps", args.timesteps), ("--n-envs", args.n_envs),
                    ("--eval-freq", args.eval_freq), ("--eval-scenarios", args.eval_scenarios),
                    ("--checkpoint-freq", args.checkpoint_freq), ("--threads", args.threads)):
        if v is not None and v < 1:
            raise UsageError(f"{flag} must be >= 1, got {v}")
    if args.early_stop < 0:
        raise UsageError(f"--early-stop must be >= 0, got {args.early_stop}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")


def _read_run(meta_path: Path, out: Path) -> dict[str, Any]:
    """The run.json of a run to resume, checked."""
    if not meta_path.is_file():
        raise UsageError(f"--resume: {out} holds no run (no run.json)")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UsageError(f"--resume: {meta_path} is not a readable run file ({exc})") from None
    need = {"algo": str, "base": str, "config": dict, "seed": int, "timesteps": int,
            "segments": list}
    if not isinstance(meta, dict) or any(not isinstance(meta.get(k), t) for k, t in need.items()):
        raise UsageError(f"--resume: {meta_path} is not a run file of train.py (needs "
                         f"{', '.join(need)})")
    return meta


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter,
                     argparse.RawDescriptionHelpFormatter):
    """--help shows every default and keeps the description's layout."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; the defaults are the recipe of docs/rl.md (PPO on CTC with the
    section's config)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=_HelpFormatter)
    ap.add_argument("--algo", choices=sorted(ALGOS), default="ppo",
                    help="SB3 algorithm (its section of --config)")
    ap.add_argument("--base", choices=(*registry.names(), "none"), default="ctc",
                    help="base controller the residual corrects ('none': a torque agent)")
    ap.add_argument("--timesteps", type=int, default=None,
                    help="total agent steps (None: n_timesteps of the config)")
    ap.add_argument("--seed", type=int, default=0, help="run seed (sub-env i: seed + i)")
    ap.add_argument("--out", type=Path, default=None,
                    help="run directory (None: runs/{algo}_{base}_s{seed})")
    ap.add_argument("--resume", action="store_true",
                    help="continue from the newest checkpoint in --out")
    ap.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="hyperparameter YAML")
    ap.add_argument("--n-envs", type=int, default=None, help="None: the config's n_envs")
    ap.add_argument("--eval-freq", type=int, default=None,
                    help="agent steps between validation runs (None: the config's)")
    ap.add_argument("--eval-scenarios", type=int, default=None,
                    help="validation episodes per evaluation (None: the config's)")
    ap.add_argument("--no-initial-eval", action="store_true",
                    help="skip the step-0 validation (the base alone's score)")
    ap.add_argument("--checkpoint-freq", type=int, default=None,
                    help="agent steps between checkpoints (None: the config's)")
    ap.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                    help="override env_kwargs of the config (values parsed as YAML)")
    ap.add_argument("--tensorboard-log", type=Path, default=None, metavar="DIR",
                    help="also write TensorBoard event files to DIR/<run name>")
    ap.add_argument("--early-stop", type=int, default=0, metavar="P",
                    help="stop after P evaluations without a better validation ratio to the "
                         "base (0: never)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_arguments(ap)
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = Path("runs") / f"{args.algo}_{args.base}_s{args.seed}"
    return args


def main(argv: list[str] | None = None) -> int:
    """The CLI: a user error is one line on stderr and exit code 2; ``--seeds``: a seed
    sweep, one run per seed (:mod:`baselines.rl.sweep`)."""
    if sweep.requested(argv):
        return sweep.main(argv, main)
    try:
        return _main(argv)
    except UsageError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2


@contextlib.contextmanager
def _setup(what: str) -> Iterator[None]:
    """Turn the user errors of one set-up step into a UsageError naming the step."""
    try:
        yield
    except UsageError:
        raise
    except USER_ERRORS as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"{what}: {msg}") from None


def _run_config(args: argparse.Namespace, meta_path: Path
                ) -> tuple[dict[str, Any], dict[str, Any], int, int]:
    """(run.json's meta, the config section, the seed, the total timesteps) of a new or
    resumed run."""
    if args.resume:
        meta = _read_run(meta_path, args.out)
        if meta["algo"] != args.algo or meta["base"] != args.base:
            raise UsageError(f"--resume: {args.out} is a {meta['algo']}/{meta['base']} run, not "
                             f"{args.algo}/{args.base}")
        sec = meta["config"]
        seed = meta["seed"]
        total = int(args.timesteps) if args.timesteps is not None else meta["timesteps"]
    else:
        if meta_path.is_file():
            raise UsageError(f"{args.out} already holds a run: use --resume or another --out")
        with _setup(f"--config {args.config}"):
            sec = load_config(args.config, args.algo, args.base)
            env_kw = sec.get("env_kwargs") or {}
            if not isinstance(env_kw, dict):
                raise ValueError(f"env_kwargs must be a mapping, got {type(env_kw).__name__}")
            float(sec["n_timesteps"])
        with _setup("--env-kwargs"):
            sec["env_kwargs"] = {**env_kw, **_parse_overrides(args.env_kwargs)}
            if args.base != "none" and "base_gains" not in sec["env_kwargs"]:
                # the base's every gain as trained, pinned: a later tuning of any of the
                # registry's gains does not change the base this agent is deployed on
                sec["env_kwargs"]["base_gains"] = registry.gain_vector(args.base)
        for key, val in (("n_envs", args.n_envs), ("eval_freq", args.eval_freq),
                         ("eval_scenarios", args.eval_scenarios),
                         ("checkpoint_freq", args.checkpoint_freq)):
            if val is not None:
                sec[key] = val
        seed = args.seed
        total = int(args.timesteps if args.timesteps is not None else float(sec["n_timesteps"]))
        meta = {
            "algo": args.algo, "base": args.base, "seed": seed, "timesteps": total,
            "env_id": ENV_ID, "env_kwargs": sec.get("env_kwargs", {}), "config": sec,
            "config_file": str(args.config), "git": git_commit(),
            "versions": {"python": platform.python_version(), "torch": th.__version__,
                         "numpy": np.__version__,
                         "stable_baselines3": __import__("stable_baselines3").__version__},
            "torch_threads": args.threads, "segments": [],
        }
    return meta, sec, seed, total


def _episodes(args: argparse.Namespace, sec: dict[str, Any], meta: dict[str, Any]
              ) -> tuple[dict[str, Any], dict[str, Any], list[Any] | None, dict[str, float] | None]:
    """(training env kwargs, validation env kwargs, validation episodes or None, the
    base-ITAE reward weights or None) of the config."""
    env_kwargs = dict(sec.get("env_kwargs") or {})
    scenario = env_kwargs.setdefault("scenario", "random")
    if scenario not in TRAIN_SCENARIOS:
        raise UsageError(f"training uses scenario 'random' or {SUITE_TRAIN!r} only (held-out "
                         f"suite disjointness, baselines/suites/heldout.py), got {scenario!r}")
    norm = sec.get("reward_normalisation", "none") or "none"
    if norm not in NORMALISATIONS:
        raise UsageError(f"reward_normalisation must be one of {NORMALISATIONS}, got {norm!r}")
    if sec.get("train_fidelity") is not None and scenario != SUITE_TRAIN:
        raise UsageError(f"train_fidelity needs scenario {SUITE_TRAIN!r} (a random family "
                         "draws its own plant: its 'fidelity' field)")
    if norm != "none" and scenario != SUITE_TRAIN:
        raise UsageError(f"reward_normalisation {norm!r} needs scenario {SUITE_TRAIN!r} (a "
                         "fixed list of scenarios to weigh)")
    if norm == "base_itae_plant" and sec.get("train_fidelity") is None:
        raise UsageError("reward_normalisation 'base_itae_plant' weighs each episode on its "
                         "drawn plant: it needs train_fidelity (without it, use 'base_itae')")
    with _setup("deploy_env_kwargs"):
        deploy = sec.get("deploy_env_kwargs") or {}
        if not isinstance(deploy, dict):
            raise ValueError(f"deploy_env_kwargs must be a mapping, got {type(deploy).__name__}")
    # validation sees the agent as deployed (the leaderboard applies the same kwargs)
    train_kwargs, eval_kwargs = dict(env_kwargs), {**env_kwargs, **deploy}
    entries = None
    weights = None
    if scenario == SUITE_TRAIN:
        from baselines.suites.benchmark import PATHS

        with _setup("suite_path"):
            path = str(sec.get("suite_path", "paper"))
            train_eps = suite_scenarios("train", path)
            entries = suite_entries(suite_scenarios("validation", path),
                                    int(sec.get("eval_scenarios", 6)))
        traj = {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(PATHS[path]).items()}
        with _setup("train_fidelity"):  # domain randomisation of the drive train
            pool = ScenarioPool(tuple(e.scenario for e in train_eps), name=SUITE_TRAIN,
                                fidelity=sec.get("train_fidelity"))
        if pool.fidelity is not None:
            # validate on the plants trained on: each validation episode on one fixed draw
            # of the mixture (seeded from the validation range, never a training stream)
            rng = np.random.default_rng(VALIDATION_SEED0)
            entries = [dataclasses.replace(e, scenario=pool.on_drawn_plant(e.scenario, rng))
                       for e in entries]
        train_kwargs.update(scenario=pool, trajectory=traj)
        eval_kwargs.update(scenario="paper", trajectory=traj)
        if norm != "none":
            # each scenario's base on its own plant: the fixed weights, and run.json's record
            # (what the Q-fit diagnostic weighs by) also when the plant is drawn
            t0 = time.perf_counter()
            base_kw = {**env_kwargs, "trajectory": traj, "scenario": "paper"}
            with _setup("environment arguments (env_kwargs)"):
                itae = base_itae(args.base, base_kw, train_eps)
            meta["base_itae"] = {e.id: float(v) for e, v in zip(train_eps, itae, strict=True)}
            weights = (PlantWeights(args.base, base_kw, train_eps) if norm == "base_itae_plant"
                       else dict(zip((e.scenario.name for e in train_eps),
                                     weights_of(itae).tolist(), strict=True)))
            where = "on each drawn plant, as the episode starts" if norm == "base_itae_plant" \
                else "of the scenario"
            print(f"base ITAE* on {len(train_eps)} training scenarios: median "
                  f"{np.median(itae):.4g} ({time.perf_counter() - t0:.1f} s); rewards x "
                  f"1/ITAE*_base {where} (an episode of the base returns "
                  f"-{float(env_kwargs.get('reward_scale', 1.0)):g})", flush=True)
    return train_kwargs, eval_kwargs, entries, weights


def _model(args: argparse.Namespace, sec: dict[str, Any], env: VecEnv, seed: int, out: Path,
           ckpt_dir: Path) -> BaseAlgorithm:
    """The model: resumed from its last checkpoint, or built from the config."""
    run_name = f"{args.algo}_{args.base}_s{seed}_{out.name}"
    logger = make_logger(out, args.tensorboard_log, run_name)
    if args.resume:
        try:
            model = load_checkpoint(args.algo, ckpt_dir, env)
        except RuntimeError as exc:
            raise UsageError(str(exc)) from None
        model.set_logger(logger)
        env.seed(seed)  # the scenario stream restarts; networks and buffer carry over
        print(f"resumed {out} at {model.num_timesteps} timesteps"
              + (f" (replay buffer {model.replay_buffer.size()} transitions)"
                 if hasattr(model, "replay_buffer") else ""), flush=True)
    else:
        with _setup(f"--config {args.config} (hyperparameters)"):
            model = build_model(args.algo, sec, env, seed, out, logger)
    return model


def _main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    _positive_flags(args)
    out: Path = args.out
    th.set_num_threads(args.threads)
    meta_path = out / "run.json"
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a directory")
    meta, sec, seed, total = _run_config(args, meta_path)
    if total < 1:
        raise UsageError(f"--timesteps must be >= 1, got {total}")
    train_kwargs, eval_kwargs, entries, weights = _episodes(args, sec, meta)
    with _setup("n_envs / --seed"):
        n_envs = sec.get("n_envs", 1)
        if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        check_training_seed(seed, n_envs)
    with _setup(f"--out {out}"):
        out.mkdir(parents=True, exist_ok=True)

    with _setup("frame_stack"):
        n_stack = sec.get("frame_stack", 1) or 1
        if isinstance(n_stack, bool) or not isinstance(n_stack, int) or n_stack < 1:
            raise ValueError(f"frame_stack must be an integer >= 1, got {n_stack!r}")
    with _setup("environment arguments (env_kwargs)"):
        env = make_train_env(args.base, train_kwargs, n_envs, seed, weights, n_stack)
        make_env(args.base, eval_kwargs).close()  # a bad argument fails here, not mid-run
    ckpt_dir = out / "checkpoints"
    model = _model(args, sec, env, seed, out, ckpt_dir)
    start_steps = int(model.num_timesteps)
    meta["timesteps"] = total
    meta_path.write_text(json.dumps(_jsonable(meta), indent=2) + "\n")
    if start_steps >= total:
        print(f"{out}: already at {start_steps} >= {total} timesteps")
        model.save(out / "model.zip")
        return 0

    ckpt_freq = int(sec.get("checkpoint_freq", 10_000))
    callbacks = [
        CheckpointCallback(save_freq=max(ckpt_freq // n_envs, 1), save_path=str(ckpt_dir),
                           name_prefix="model", save_replay_buffer=True,
                           save_vecnormalize=True),
        ITAEEvalCallback(args.base, eval_kwargs, entries if entries is not None else
                         validation_suite(int(sec.get("eval_scenarios", 4))),
                         int(sec.get("eval_freq", 10_000)), out,
                         initial=not args.no_initial_eval, early_stop=args.early_stop,
                         wrap=(lambda m: FrameStacked(m, n_stack)) if n_stack > 1 else None),
    ]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=total - start_steps, callback=CallbackList(callbacks),
                reset_num_timesteps=False, progress_bar=not args.no_progress)
    model.save(out / "model.zip")
    meta["segments"].append({"start": start_steps, "end": int(model.num_timesteps),
                             "wall_s": round(time.perf_counter() - wall0, 2),
                             "cpu_s": round(time.process_time() - cpu0, 2),
                             "host": platform.node(), "pid": os.getpid()})
    meta["timesteps_done"] = int(model.num_timesteps)
    if callbacks[1].stopped:
        meta["early_stopped"] = int(model.num_timesteps)
    meta_path.write_text(json.dumps(_jsonable(meta), indent=2) + "\n")
    env.close()
    print(f"saved {out / 'model.zip'} at {model.num_timesteps} timesteps", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
