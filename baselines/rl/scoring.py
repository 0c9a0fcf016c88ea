"""Per-episode scoring of a residual policy on suite episodes, through the evaluation engine
(:func:`baselines.engine.evaluate`: its records).

:func:`score_episodes` runs one deterministic episode of a policy per suite episode, all in
one native vector environment (one batch of the engine's vector loop), and reports per
episode ITAE* (the termination charge included), ITAE, ITASE, IASE, lost, when it ended, the
RMS of the residual, and the **chattering** of the final command: the mean |Δτ| per control
period of the saturated torque, max over actuators (the engine's record: the measure of
:func:`baselines.engine.runner.effort`), with the episode's budget
(:func:`baselines.engine.rules.chatter_budget`: NaN on an episode with a fault). The
policy's recurrent state is carried across the episode (SB3's ``predict(obs, state,
episode_start)``: ``episode_start`` is true on the first step only).

:func:`admissibility` applies the analytic laws' chattering rule (the tuning's, a quantile
over the fault-free episodes, :mod:`baselines.engine.admissibility`) to a policy's records.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines.rl.agents import env_kwargs_from_config


def fault_free(episodes: Sequence[Any]) -> list[Any]:
    """The episodes without a fault (the ones the chattering rule judges)."""
    return [e for e in episodes if not e.scenario.faults]


class _Recorded:
    """A policy whose actions are kept, step by step (the residual's RMS over each episode's
    own steps); ``predict`` is passed through unchanged."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.actions: list[np.ndarray] = []

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        a, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                       deterministic=deterministic)
        self.actions.append(np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0))
        return a, state


def score_episodes(policy: Any, base: str, env_kwargs: dict[str, Any],
                   episodes: Sequence[Any]) -> list[dict[str, Any]]:
    """One deterministic episode of ``policy`` per episode, all in one batch of the
    evaluation engine (:func:`baselines.engine.evaluate`: the policy's recurrent state
    carried across the episode) on the environment of ``env_kwargs``; per episode a dict of
    the engine's record (module docstring; ``chatter`` and ``chatter_budget`` in N m) and
    the residual's RMS.

    :param episodes: suite episodes (``scenario``, ``seed``, ``path``: all on one path,
        whose reference is used; a path of None: ``env_kwargs``' trajectory), of one track
        (the engine batches a path's episodes by track).
    """
    from baselines.engine.evaluate import evaluate
    from baselines.engine.policies import Policy
    from baselines.suites.benchmark import PATHS
    from schonflies_env.task.trajectory import TrajectoryConfig

    paths = {getattr(e, "path", None) for e in episodes}
    if len(paths) != 1:
        raise ValueError(f"score_episodes needs episodes of one path, got {sorted(paths)}")
    kw = env_kwargs_from_config(env_kwargs)
    kw.pop("scenario", None)
    traj = kw.pop("trajectory", None)
    fidelity = kw.pop("fidelity", None)  # the engine's argument (the records carry it)
    path = paths.pop()
    traj = PATHS[path] if path is not None else (traj or TrajectoryConfig())
    rec_policy = _Recorded(policy)
    pol = Policy("agent", "<rl agent>", "residual" if base not in (None, "none") else "python",
                 rec_policy, {**kw, "base": base})
    env: dict[str, Any] = {}

    def keep(venv: Any) -> None:
        core = venv.core
        env.update(torque=core.injection == "torque", dt=core.dt, k=core.agents.agent_period,
                   unit=core.residual_scale * (core.sim.tau_max if core.injection == "torque"
                                               else 1.0))

    recs = evaluate(list(episodes), [pol], task=False, progress=False, fidelity=fidelity,
                    trajectory=traj, on_env=keep)
    acts = np.stack(rec_policy.actions) if rec_policy.actions else np.zeros((0, len(recs), 4))
    L = env["dt"] / env["k"]
    out = []
    for j, r in enumerate(recs):
        periods = round((r.lost_at if r.lost else traj.duration) / L)
        steps = max(1, -(-periods // env["k"]))  # the agent steps of this episode
        sq = np.mean((env["unit"] * acts[:steps, j]) ** 2, axis=1)
        out.append({"itae_charged": r.itae_star, "ITAE": r.itae, "ITASE": r.itase,
                    "IASE": r.iase, "lost": r.lost,
                    "t_end": float(steps * env["dt"]) if r.lost else float(traj.duration),
                    "residual_rms": float(np.sqrt(sq.mean())),
                    "residual_unit": "N m" if env["torque"] else "rad/s^2",
                    "chatter": r.chatter, "chatter_budget": r.chatter_budget})
    return out


def admissibility(chatter: Sequence[float], budget: Sequence[float]) -> dict[str, Any]:
    """The analytic laws' chattering rule (:mod:`baselines.engine.admissibility`, the one rule for
    every policy) on one policy's episodes: over those with a finite budget (the fault-free
    ones), the ``chatter_quantile`` quantile of chatter / budget <= 1; also the worst ratio."""
    from controllers.params import TuningParams

    pairs = [(float(c), float(b)) for c, b in zip(chatter, budget, strict=True)
             if math.isfinite(b)]
    if not pairs:
        return {"n_judged": 0, "max_ratio": math.nan, "statistic": math.nan,
                "median_chatter": math.nan, "max_chatter": math.nan, "admissible": None}
    ratio = np.array([c / b for c, b in pairs])
    q = TuningParams().chatter_quantile
    stat = float(np.quantile(ratio, q))
    return {"n_judged": len(pairs), "max_ratio": float(ratio.max()), "statistic": stat,
            "quantile": q, "median_chatter": float(np.median([c for c, _ in pairs])),
            "max_chatter": float(np.max([c for c, _ in pairs])), "admissible": stat <= 1.0}


__all__ = ["admissibility", "fault_free", "score_episodes"]
