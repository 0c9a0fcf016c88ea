"""Policies: whatever a user names becomes one batched policy the engine can run.

A policy spec is one of

* a registered controller's name (``"anfitsm"``; third-party packages register through
  the entry-point group ``schonflies_ftc.controllers``, :func:`controllers.registry.names`);
* ``"package.module:Object"``: a :class:`~controllers.base.Controller` subclass (built with
  its defaults), a controller or any object with SB3's ``predict(obs, state,
  episode_start, deterministic)``, or a function of no arguments returning one;
* a path: an SB3 ``.zip`` or a ``train.py`` run directory (its ``run.json`` gives the
  algorithm, the base controller and the environment the agent was trained on, so a
  residual agent runs on its base; :func:`load_run`, the one loader of a run directory);
* in Python, the object itself (a controller, an SB3 model, anything with ``predict``).

:func:`resolve_policy` turns it into a :class:`Policy`: ``kind`` says how it runs
(:data:`baselines.engine.records.KINDS`): a compiled law in the compiled closed loop (the
fast path), everything else on the native vector environment with one ``predict`` per
agent step for the whole batch (:mod:`baselines.engine.loop`).
"""

from __future__ import annotations

import importlib
import inspect
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.engine.integrity import IntegrityError, verify_run
from controllers import registry
from controllers.base import Controller
from schonflies_env.task import observation as O

SB3_ALGOS = ("ppo", "sac", "td3", "a2c", "ddpg")
"""SB3 algorithms tried, in order, for a ``.zip`` without a ``run.json`` beside it."""
CONTRIB_ALGOS = ("recurrentppo", "tqc")
"""sb3-contrib algorithms a ``run.json`` may name (``train.py``'s RecurrentPPO)."""
MODEL_STEMS = {"final": "model", "best": "best_model"}
"""A run directory's saved models: the last one, and the best on validation."""
ENV_KEYS = ("agent_period", "residual_scale", "injection", "reward_scale", "effort_weight",
            "error_bound", "residual_filter", "base_gains")
"""Environment arguments of a trained agent's run that its episodes are scored with (the
scenario and the path come from the suite episode)."""


class PolicyError(ValueError):
    """A policy spec that cannot be run (the message says what is wrong and why)."""


@dataclass
class Policy:
    """One resolved policy.

    :param name: display name in records and tables.
    :param spec: what the user gave (a name, ``module:Object``, a path, or a repr).
    :param kind: ``compiled`` | ``python`` | ``sb3`` | ``residual``.
    :param obj: the controller, or the object with ``predict``.
    :param env_kwargs: vector-env arguments (``base`` and ``agent_period`` for agents).
    :param run_dir: a trained agent's run directory (learning curves), else None.
    :param base: a residual agent's base controller name.
    :param meta: a run directory's ``run.json`` (empty for any other policy).
    :param model_file: the model file a run's agent was loaded from, else None.
    """

    name: str
    spec: str
    kind: str
    obj: Any
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    run_dir: Path | None = None
    base: str | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    model_file: Path | None = None

    @property
    def reward_scale(self) -> float:
        return float(self.env_kwargs.get("reward_scale", 1.0))

    def describe(self) -> dict[str, Any]:
        """What meta.json says of the policy."""
        return {"name": self.name, "spec": self.spec, "kind": self.kind, "base": self.base,
                "run_dir": None if self.run_dir is None else str(self.run_dir),
                "env_kwargs": {k: v for k, v in self.env_kwargs.items()
                               if isinstance(v, (int, float, str, bool))}}


def is_compiled(ctrl: object) -> bool:
    """Whether ``ctrl`` runs in the compiled closed loop (one of controllers.kernels' laws)."""
    from controllers.base import CompiledController

    return isinstance(ctrl, CompiledController) and ctrl.is_compiled_law


def _has_predict(obj: object) -> bool:
    return callable(getattr(obj, "predict", None))


def _from_object(obj: Any, spec: str, name: str | None) -> Policy:
    """A policy of an object already in memory."""
    if inspect.isclass(obj):
        if issubclass(obj, Controller):
            try:
                obj = obj()
            except TypeError as err:
                raise PolicyError(f"{spec}: {obj.__name__}() cannot be built with no "
                                  f"arguments ({err}); export an instance or a factory") from None
        else:
            raise PolicyError(f"{spec}: {obj.__name__} is a class but not a "
                              "controllers.base.Controller subclass")
    elif inspect.isfunction(obj) and not _has_predict(obj):
        obj = obj()
    if isinstance(obj, Controller):
        kind = "compiled" if is_compiled(obj) else "python"
        return Policy(name or type(obj).__name__, spec, kind, obj)
    if not _has_predict(obj):
        raise PolicyError(f"{spec}: {type(obj).__name__} has neither predict(obs, state, "
                          "episode_start, deterministic) nor torque(obs, state); a policy "
                          "needs SB3's predict or must subclass controllers.base.Controller")
    space = getattr(obj, "observation_space", None)
    if space is not None and tuple(getattr(space, "shape", ())) != (O.OBS_DIM,):
        raise PolicyError(f"{spec}: the agent's observation space {space.shape} does not "
                          f"match the torque environment's ({O.OBS_DIM},); a residual agent "
                          "needs its train.py run directory (run.json names its base)")
    kind = "sb3" if space is not None else "python"
    return Policy(name or type(obj).__name__, spec, kind, obj)


class FrameStacked:
    """A model trained on ``VecFrameStack(env, n_stack)`` as a policy of the plain
    environment: ``predict`` keeps the last ``n_stack`` observations in ``state`` (zeros
    before an episode's first, as ``VecFrameStack`` after a reset)."""

    def __init__(self, model: Any, n_stack: int) -> None:
        if n_stack < 1:
            raise ValueError(f"n_stack must be >= 1, got {n_stack}")
        self.model, self.n_stack = model, int(n_stack)

    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        obs = obs[None] if single else obs
        n, d = obs.shape
        stack = (np.zeros((n, d * self.n_stack), dtype=np.float32) if state is None
                 else np.roll(np.asarray(state, dtype=np.float32), -d, axis=1))
        if episode_start is not None and state is not None:
            stack[np.asarray(episode_start, dtype=bool).reshape(n)] = 0.0
        stack[:, -d:] = obs
        action, _ = self.model.predict(stack, deterministic=deterministic)
        return (action[0] if single else action), stack


def _algo_classes() -> dict[str, Any]:
    """The classes that load a saved model, by the algorithm name of ``run.json``: SB3's own
    also for the project's residual agents (ResidualSAC/TD3 differ from SAC/TD3 only in
    training; their features extractor is imported by name from the zip)."""
    import stable_baselines3 as sb3

    classes = {a: getattr(sb3, a.upper()) for a in SB3_ALGOS}
    import sb3_contrib

    classes["recurrentppo"] = sb3_contrib.RecurrentPPO
    classes["tqc"] = sb3_contrib.TQC
    return classes


def _load_sb3(zip_path: Path, algo: str | None) -> Any:
    """An SB3 model from a zip (``algo`` from run.json, else each of SB3_ALGOS in turn)."""
    import zipfile

    if not zipfile.is_zipfile(zip_path):
        raise PolicyError(f"{zip_path}: not an SB3 model (.zip saved by model.save)")
    classes = _algo_classes()
    order = [algo] if algo else list(SB3_ALGOS)
    errors = []
    for a in order:
        if a not in classes:
            raise PolicyError(f"{zip_path}: unknown algorithm {a!r} in run.json")
        try:
            return classes[a].load(zip_path, device="cpu")
        except Exception as err:  # noqa: BLE001 - try the next algorithm
            errors.append(f"{a}: {type(err).__name__}")
    raise PolicyError(f"{zip_path}: not an SB3 model this project can load ({'; '.join(errors)})")


def _load_model(path: Path, run_dir: Path, stem: str, meta: dict[str, Any],
                loaders: Mapping[str, Callable[[Path], Any]]) -> tuple[Any, Path]:
    """(the saved model, its file) of a run directory or an SB3 zip."""
    algo = meta.get("algo")
    if algo in loaders:  # an algorithm of the floors above (behaviour cloning's model.pt)
        return loaders[algo](run_dir / stem), run_dir / stem
    zip_path = run_dir / f"{stem}.zip" if path.is_dir() else path
    if path.is_dir() and not zip_path.is_file():
        raise PolicyError(f"{path}: directory without {zip_path.name} (a train.py run "
                          "directory holds model.zip and run.json)")
    if zip_path.suffix != ".zip":
        raise PolicyError(f"{path}: not an SB3 zip (expected a .zip saved by model.save, or "
                          "a train.py run directory)")
    return _load_sb3(zip_path, algo), zip_path


def load_run(path: Path | str, which: str = "final", name: str | None = None,
             loaders: Mapping[str, Callable[[Path], Any]] | None = None) -> Policy:
    """The agent of a ``train.py`` run directory (or of an SB3 zip) as a :class:`Policy`:
    the one loader of a run.  A run in a folder of shipped runs is checked against the
    folder's checksums before anything is unpickled (:func:`verify_run`).  A frame-stacked
    agent (``config.frame_stack`` > 1) is wrapped in :class:`FrameStacked`; a residual
    agent gets its base and the environment arguments it is deployed with (:data:`ENV_KEYS`
    of its training ``env_kwargs`` and ``deploy_env_kwargs``).

    :param which: ``final`` (model) or ``best`` (best_model: the best on validation).
    :param loaders: algorithm -> function of the model's path without suffix, for the
        algorithms the engine does not load itself (``baselines.rl.offline``'s ``bc``).
    :raises IntegrityError: a shipped run whose files differ from its checksums.
    :raises PolicyError: no model, an unknown algorithm, a mismatched observation space.
    """
    if which not in MODEL_STEMS:
        raise ValueError(f"which must be 'final' or 'best', got {which!r}")
    path = Path(path)
    spec = str(path)
    run_dir = path if path.is_dir() else path.parent
    verify_run(run_dir)  # a shipped run: its files against the folder's checksums
    meta_file = run_dir / "run.json"
    meta = json.loads(meta_file.read_text()) if meta_file.is_file() else {}
    model, model_file = _load_model(path, run_dir, MODEL_STEMS[which], meta, loaders or {})
    cfg = meta.get("config") or {}
    n_stack = int(cfg.get("frame_stack", 1) or 1)
    agent = FrameStacked(model, n_stack) if n_stack > 1 else model
    base = meta.get("base")
    algo = str(meta.get("algo", type(model).__name__)).upper()
    if base in (None, "none"):
        pol = _from_object(agent, spec, name or f"{algo} ({run_dir.name})")
    else:
        pol = _residual(agent, model, spec, name or f"{_base_label(base)} + {algo} "
                        f"({run_dir.name})", meta, base)
    pol.run_dir = run_dir if meta else None
    pol.meta, pol.model_file = meta, model_file
    return pol


def _base_label(base: str) -> str:
    return registry.label(base) if base in registry.names() else base


def deployed_env_kwargs(meta: Mapping[str, Any]) -> dict[str, Any]:
    """The environment arguments a run's agent is deployed with (``meta``: its run.json):
    its training ``env_kwargs`` (the config's, else run.json's), then the deploy-time
    ``deploy_env_kwargs`` over them (the config's, then run.json's: ``ship --deploy``), e.g.
    the residual filter the recipe deploys a CTC agent behind (docs/rl.md)."""
    cfg = meta.get("config") or {}
    return {**(cfg.get("env_kwargs") or meta.get("env_kwargs") or {}),
            **(cfg.get("deploy_env_kwargs") or {}), **(meta.get("deploy_env_kwargs") or {})}


def _residual(agent: Any, model: Any, spec: str, name: str, meta: dict[str, Any],
              base: str) -> Policy:
    """A residual agent's policy on its base, with its deployed environment arguments."""
    kw = deployed_env_kwargs(meta)
    env_kwargs = {k: kw[k] for k in ENV_KEYS if k in kw}
    env_kwargs["base"] = base
    n_stack = agent.n_stack if isinstance(agent, FrameStacked) else 1
    want = (O.OBS_DIM + 4) * n_stack
    shape = tuple(model.observation_space.shape)
    if shape != (want,):
        raise PolicyError(f"{spec}: the agent's observation space {shape} does not match "
                          f"the residual environment's ({want},) on base {base!r}")
    return Policy(name, spec, "residual", agent, env_kwargs, None, base)


def _import(spec: str) -> Any:
    module, _, attr = spec.partition(":")
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as err:
        raise PolicyError(f"{spec}: cannot import {module!r} ({err})") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PolicyError(f"{spec}: module {module!r} has no {attr!r}") from None
    return obj


def _label_of(obj: Any, spec: str) -> str:
    """How a user reads a ``package.module:Object`` policy: the object's own ``label`` (a
    non-empty str), else its name in the module (two instances of one class given as
    ``mymod:J15`` and ``mymod:J2`` are "J15" and "J2", not the class's name twice)."""
    own = getattr(obj, "label", None)
    if isinstance(own, str) and own.strip():
        return own
    return spec.rpartition(":")[2]


def resolve_policy(spec: Any, name: str | None = None) -> Policy:
    """The :class:`Policy` of one spec (module docstring).

    :raises PolicyError: nothing by that name, an object that is not a policy, a path that
        is not an SB3 zip or run directory, an agent whose observation space does not match.
    """
    if not isinstance(spec, (str, Path)):  # an object: its spec says it cannot be re-made
        return _from_object(spec, f"<{type(spec).__module__}.{type(spec).__qualname__} "
                                  "object>", name)
    s = str(spec)
    if isinstance(spec, str) and s in registry.names():
        return _from_object(registry.make_controller(s), s, name or registry.label(s))
    if ":" in s and not Path(s).exists():
        obj = _import(s)
        pol = _from_object(obj, s, name or _label_of(obj, s))
        pol.spec = s
        return pol
    path = Path(s)
    if path.exists():
        try:
            return load_run(path, name=name)
        except IntegrityError as err:
            raise PolicyError(str(err)) from None
    raise PolicyError(f"{s!r} is neither a registered controller ({', '.join(registry.names())}),"
                      " a 'package.module:Object' nor an existing path")


def resolve_policies(specs: list[Any]) -> list[Policy]:
    """:func:`resolve_policy` of each, their names made unique (``name #2``...)."""
    out: list[Policy] = []
    seen: dict[str, int] = {}
    for s in specs:
        p = resolve_policy(s)
        n = seen.get(p.name, 0)
        seen[p.name] = n + 1
        if n:
            p.name = f"{p.name} #{n + 1}"
        out.append(p)
    return out


__all__ = ["ENV_KEYS", "FrameStacked", "MODEL_STEMS", "Policy", "PolicyError",
           "deployed_env_kwargs", "is_compiled", "load_run", "resolve_policies",
           "resolve_policy"]
