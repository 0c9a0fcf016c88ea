"""The evaluation engine: suite episodes x policies -> one record per episode.

    from baselines.engine import evaluate
    from baselines.suites.benchmark import load_suite
    records = evaluate(load_suite().select(split="test"), ["anfitsm", "mypkg.ctrl:MyPD",
                                                          "runs/ppo_ctc_s0"])

Every score of the project comes from here (the benchmark, the tuning, the paper's table,
the RL leaderboard, ``baselines.score`` and the training callbacks): the one scoring entry
point, over the one resolver and loader of a policy (:mod:`baselines.engine.policies`) and
the engine's two ways to run a batch (:mod:`baselines.engine.loop`). The work is cut into
chunks of one policy on at most :data:`CHUNK` episodes of one path, handed to an executor's
``map`` (in-process by default; ``process`` and ``ray``: :mod:`baselines.engine.executors`,
which then get specs and episode dicts, never Python objects of the env); a chunk's records
depend only on its policy and episodes, never on the worker, so any executor gives the same
records in the same order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from baselines.engine.executors import LocalExecutor
from baselines.engine.loop import COMPILED_BATCH, run_compiled, run_vector
from baselines.engine.policies import Policy, resolve_policies
from baselines.engine.records import EpisodeRecord
from schonflies_env.sim.fidelity import resolve_fidelity
from schonflies_env.task.trajectory import TrajectoryConfig

CHUNK = COMPILED_BATCH
"""Episodes per chunk (a task of a few seconds for a compiled law, more for Python)."""


def _episode(e: Any) -> Any:
    """A SuiteEpisode from itself or its dict (what travels to a worker)."""
    from baselines.suites.benchmark import SuiteEpisode

    return e if isinstance(e, SuiteEpisode) else SuiteEpisode.from_dict(e)


def run_chunk(payload: dict[str, Any]) -> list[EpisodeRecord]:
    """The records of one chunk: ``{"policy": spec or Policy, "episodes": [...], "task":
    bool}`` (optionally ``"fidelity"``, ``"trajectory"``: the reference instead of the
    episodes' path's, ``"on_env"``: :func:`evaluate`'s); a module-level function so that any
    executor can ship it."""
    from baselines.suites.benchmark import PATHS

    pol = payload["policy"]
    p = pol if isinstance(pol, Policy) else resolve_policies([pol])[0]
    if payload.get("name"):
        p.name = payload["name"]
    eps = [_episode(e) for e in payload["episodes"]]
    traj = payload.get("trajectory")
    if traj is None:
        if eps[0].path is None:
            raise ValueError(f"episode {eps[0].id!r} names no path: give evaluate a trajectory")
        traj = PATHS[eps[0].path]
    task = bool(payload.get("task", True))
    fid = payload.get("fidelity")
    if p.kind == "compiled":
        return run_compiled([p], eps, traj, task, fid)
    return run_vector(p, eps, traj, task, fid, on_env=payload.get("on_env"))


def chunks(policies: Sequence[Policy], episodes: Sequence[Any], task: bool = True,
           portable: bool = False, fidelity: Any = None,
           **extra: Any) -> list[dict[str, Any]]:
    """The payloads of :func:`run_chunk`: per policy, per path, runs of <= CHUNK episodes
    (a Python policy's episodes of one path in one batch: one ``predict`` per step for
    all).  ``portable``: specs and episode dicts only (for executors that pickle);
    ``extra``: further payload entries of every chunk (``trajectory``, ``on_env``)."""
    by_path: dict[tuple[str, str], list[Any]] = {}
    for e in episodes:  # one path per batch; the tracks apart (only the unrecoverable
        by_path.setdefault((e.path, e.track), []).append(e)  # ones log the state at a loss)
    out = []
    for p in policies:
        size = CHUNK if p.kind == "compiled" else max(len(v) for v in by_path.values())
        for eps in by_path.values():
            for lo in range(0, len(eps), size):
                part = eps[lo:lo + size]
                out.append({"policy": p.spec if portable else p, "name": p.name,
                            "episodes": [e.to_dict() for e in part] if portable else part,
                            "task": task, "fidelity": fidelity, **extra})
    return out


def evaluate(episodes: Sequence[Any], policies: Sequence[Any], executor: Any = None,
             task: bool = True, progress: bool = True, fidelity: Any = None,
             trajectory: TrajectoryConfig | None = None,
             on_env: Callable[[Any], None] | None = None) -> list[EpisodeRecord]:
    """Every policy on every suite episode, one deterministic episode each.

    :param episodes: :class:`~baselines.suites.benchmark.SuiteEpisode` (or their dicts).
    :param policies: specs or :class:`Policy` objects (:mod:`baselines.engine.policies`).
    :param executor: an object with ``map(fn, items, desc)`` (default in-process).
    :param task: also the task-space criteria (a task-error log per compiled batch).
    :param fidelity: the plant's drive train for every episode (a level name, a dict of the
        effects' parameters or a ``Fidelity``, docs/fidelity.md); None: each scenario's own
        (the suite's: ideal).  The policies keep their nominal rigid model.
    :param trajectory: the reference of every episode instead of its path's (an agent scored
        on the reference it was trained on; an episode of path None needs it).
    :param on_env: called with the vector environment of each batch of a Python policy after
        its reset (what an environment resolved: residual scale, injection), in-process
        executors only.
    :returns: records, policy by policy, each policy's in the order of ``episodes`` grouped
        by path (paths in order of first appearance).
    """
    eps = [_episode(e) for e in episodes]
    if not eps:
        raise ValueError("evaluate needs at least one suite episode")
    pols = [p if isinstance(p, Policy) else None for p in policies]
    todo = [s for s, p in zip(policies, pols, strict=True) if p is None]
    resolved = iter(resolve_policies(todo)) if todo else iter(())
    pols = [p if p is not None else next(resolved) for p in pols]
    if not pols:
        raise ValueError("evaluate needs at least one policy")
    names = [p.name for p in pols]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be unique, got {names}")
    ex = executor or LocalExecutor()
    portable = getattr(ex, "name", "local") != "local"
    if portable:
        bad = [p.spec for p in pols if p.spec.startswith("<") or " object at " in p.spec]
        if bad:
            raise ValueError(f"policies given as objects cannot travel to {ex.name} workers: "
                             f"{bad}; give a registered name, module:Object or a path")
    if portable and on_env is not None:
        raise ValueError(f"on_env is a function of this process: it cannot travel to "
                         f"{ex.name} workers")
    if fidelity is not None:
        resolve_fidelity(fidelity)  # a bad level or parameter fails before any work
        if portable and not isinstance(fidelity, (str, dict)):
            fidelity = resolve_fidelity(fidelity).to_dict()
    extra: dict[str, Any] = {k: v for k, v in (("trajectory", trajectory), ("on_env", on_env))
                             if v is not None}
    parts = ex.map(run_chunk, chunks(pols, eps, task, portable, fidelity, **extra),
                   desc="evaluate" if progress else False)
    return [r for part in parts for r in part]


__all__ = ["CHUNK", "LocalExecutor", "chunks", "evaluate", "run_chunk"]
