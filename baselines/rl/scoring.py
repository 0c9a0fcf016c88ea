"""Per-episode scoring of a residual policy on suite episodes: the one seam the evaluation
engine replaces (``baselines/engine``).

:func:`score_episodes` runs one deterministic episode of a policy per suite episode, all in
one native vector environment, and reports per episode ITAE* (the termination charge
included), ITAE, ITASE, IASE, lost, when it ended, the RMS of the residual, and the
**chattering** of the final command: the mean |Δτ| per control period of the saturated
torque, max over actuators (:class:`schonflies_env.envs.residual.EffortMeter`, the measure
of :func:`baselines.runner.effort`), with the episode's admissibility budget
(:func:`baselines.tuning.chatter_budget`: NaN on an episode with a fault).  The policy's
recurrent state is carried across the episode (SB3's ``predict(obs, state,
episode_start)``: ``episode_start`` is true on the first step only).

:func:`admissibility` applies the analytic laws' chattering rule to a policy's records on
fault-free episodes: admissible iff mean |Δτ| <= budget on every one of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines.rl.agents import env_kwargs_from_config
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv


def fault_free(episodes: Sequence[Any]) -> list[Any]:
    """The episodes without a fault (the ones the chattering rule judges)."""
    return [e for e in episodes if not e.scenario.faults]


def _budgets(episodes: Sequence[Any]) -> list[float]:
    from baselines.tuning import chatter_budget
    from controllers.params import TuningParams

    tp = TuningParams()
    return [chatter_budget(e.scenario, tp) for e in episodes]


def score_episodes(policy: Any, base: str, env_kwargs: dict[str, Any],
                   episodes: Sequence[Any]) -> list[dict[str, Any]]:
    """One deterministic episode of ``policy`` per episode, in one native vector environment
    made with ``env_kwargs``; per episode a dict (module docstring; ``chatter`` and
    ``chatter_budget`` in N m).

    :param episodes: suite episodes (``scenario``, reset ``seed``, ``path``: all on one
        path, whose reference is used) or anything with ``scenario`` and ``seed`` and no
        ``path`` (then ``env_kwargs``' trajectory, e.g. the training callback's entries).
    """
    from baselines.benchmark.suite import PATHS

    paths = {getattr(e, "path", None) for e in episodes}
    if len(paths) != 1:
        raise ValueError(f"score_episodes needs episodes of one path, got {sorted(paths)}")
    kw = env_kwargs_from_config(env_kwargs)
    c = float(kw.get("reward_scale", 1.0))
    path = paths.pop()
    kw["scenario"] = [e.scenario for e in episodes]
    if path is not None:
        kw["trajectory"] = PATHS[path]
    n = len(episodes)
    venv = SchonfliesFTCVectorEnv(n, base=base, **kw)
    meter = venv.core.agents.meter_effort()
    obs, _ = venv.reset(seed=[int(e.seed) for e in episodes])
    ret, sq = np.zeros(n), np.zeros(n)  # sq: sum over agent steps of the mean squared residual
    steps = np.zeros(n, dtype=int)
    done = np.zeros(n, dtype=bool)
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    core = venv.core
    torque = core.injection == "torque"
    unit = core.residual_scale * (core.sim.tau_max if torque else 1.0)
    budget = _budgets(episodes)
    state, start = None, np.ones(n, dtype=bool)
    while not done.all():
        action, state = policy.predict(obs, state=state, episode_start=start,
                                       deterministic=True)
        start = np.zeros(n, dtype=bool)
        a = np.asarray(action, dtype=np.float64)
        live = ~done
        sq[live] += np.mean((unit * np.clip(a[live], -1.0, 1.0)) ** 2, axis=1)
        obs, r, term, trunc, info = venv.step(a)
        ret[live] += r[live]
        steps[live] += 1
        ended = live & (term | trunc)
        fi = info.get("final_info", {})
        chatter = meter.mean_dtau(last=True)  # the autoreset moved the ended rows' values
        for i in np.flatnonzero(ended):
            lost = bool(fi["lost"][i])
            out[i] = {"itae_charged": -ret[i] / c if lost else float(fi["ITAE"][i]),
                      "ITAE": float(fi["ITAE"][i]), "ITASE": float(fi["ITASE"][i]),
                      "IASE": float(fi["IASE"][i]), "lost": lost,
                      "t_end": float(steps[i] * core.dt),
                      "residual_rms": float(np.sqrt(sq[i] / steps[i])),
                      "residual_unit": "N m" if torque else "rad/s^2",
                      "chatter": float(chatter[i]), "chatter_budget": budget[i]}
        done |= ended
    venv.close()
    return out


def admissibility(chatter: Sequence[float], budget: Sequence[float]) -> dict[str, Any]:
    """The chattering rule on one policy's episodes: over those with a finite budget (the
    fault-free ones), the worst ratio chatter / budget and whether it is <= 1."""
    pairs = [(float(c), float(b)) for c, b in zip(chatter, budget, strict=True)
             if math.isfinite(b)]
    if not pairs:
        return {"n_judged": 0, "max_ratio": math.nan, "median_chatter": math.nan,
                "max_chatter": math.nan, "admissible": None}
    ratio = [c / b for c, b in pairs]
    return {"n_judged": len(pairs), "max_ratio": float(np.max(ratio)),
            "median_chatter": float(np.median([c for c, _ in pairs])),
            "max_chatter": float(np.max([c for c, _ in pairs])),
            "admissible": bool(np.max(ratio) <= 1.0)}


__all__ = ["admissibility", "fault_free", "score_episodes"]
