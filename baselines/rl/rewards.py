"""The training reward's weights: every episode's return measured against its base's.

With w = 1 / ITAE*_base an episode's return is -c ITAE*/ITAE*_base (c: ``reward_scale``),
so an episode weighs the same whatever the base's error on it: the base alone returns -c.
Two sources of w (``reward_normalisation`` in the configs):

* ``base_itae`` — one weight per training scenario, the base alone on the scenario's own
  (fixed) plant, computed once before training (:func:`base_itae`).
* ``base_itae_plant`` — domain randomisation (``train_fidelity``): the plant is drawn at
  every reset, so the weight is the base alone on *that* plant, computed when the episode
  starts (:class:`PlantWeights`).  A worn drive's base ITAE* is ~15x the ideal plant's on
  the same scenario; weights from the ideal plant would make worn episodes dominate.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from baselines.rl.agents import BaseAlone, env_kwargs_from_config

ITAE_FLOOR = 1e-4
"""chosen: the smallest base ITAE* a scenario's weight divides by (ANFITSM-TDE's fault-free
ITAE is ~1.5e-3): a near-perfect base does not give one scenario a runaway weight."""
NORMALISATIONS = ("none", "base_itae", "base_itae_plant")

WeightOf = Callable[[Sequence[Any]], np.ndarray]
"""Weights of a list of scenarios (the episodes the sub-environments just started)."""


def base_itae(base: str, env_kwargs: dict[str, Any], episodes: list[Any]) -> np.ndarray:
    """ITAE* (termination charge included) of the base alone on every suite episode, on the
    residual environment with a zero residual (bit for bit the base's own episodes),
    through the evaluation engine (on the training reference of ``env_kwargs``)."""
    from baselines.engine.evaluate import evaluate
    from baselines.engine.policies import Policy

    kw = env_kwargs_from_config(env_kwargs)
    traj = kw.pop("trajectory")
    env = {k: v for k, v in kw.items() if k not in ("scenario", "reward_scale", "base")}
    pol = Policy(f"{base} alone", base, "residual", BaseAlone(), {**env, "base": base})
    recs = evaluate(list(episodes), [pol], task=False, progress=False, trajectory=traj)
    return np.array([r.itae_star for r in recs])


def weights_of(itae: np.ndarray) -> np.ndarray:
    """w = 1 / ITAE*_base, the base's ITAE* floored at :data:`ITAE_FLOOR`."""
    return 1.0 / np.maximum(np.asarray(itae, dtype=float), ITAE_FLOOR)


def by_name(weights: Mapping[str, float]) -> WeightOf:
    """The fixed weights of ``base_itae``, looked up by scenario name."""
    table = dict(weights)
    return lambda scs: np.array([table[s.name] for s in scs], dtype=float)


class PlantWeights:
    """w = 1 / ITAE*_base of each started episode on its own drawn plant.

    The pool's scenarios carry the drawn plant in ``scenario.fidelity`` (ScenarioPool with
    ``fidelity``); the suite episode of the same name with that scenario is run by the base
    alone through the evaluation engine — the very episode the agent's zero residual would
    give.  Episodes that start together are scored in one vectorised call.

    :param base: the base controller's registry name.
    :param env_kwargs: the training environment's config kwargs (trajectory included).
    :param episodes: the suite episodes the pool draws from (keyed by scenario name).
    """

    def __init__(self, base: str, env_kwargs: dict[str, Any], episodes: Sequence[Any]) -> None:
        self.base, self.env_kwargs = base, dict(env_kwargs)
        self._episodes = {e.scenario.name: e for e in episodes}

    def __call__(self, scenarios: Sequence[Any]) -> np.ndarray:
        missing = [s.name for s in scenarios if s.name not in self._episodes]
        if missing:
            raise KeyError(f"scenario {missing[0]!r} is not one of the pool's episodes")
        eps = [dataclasses.replace(self._episodes[s.name], scenario=s) for s in scenarios]
        return weights_of(base_itae(self.base, self.env_kwargs, eps))


class ScenarioRewardScale(VecEnvWrapper):
    """Rewards of each sub-environment scaled by its current episode's weight
    (``weight_of([scenario])``).  The scenario of each sub-environment is read at reset and
    after every episode end (``get_attr("scenario")``: the new episode's)."""

    def __init__(self, venv: VecEnv, weight_of: WeightOf | Mapping[str, float]) -> None:
        super().__init__(venv)
        self.weight_of = by_name(weight_of) if isinstance(weight_of, Mapping) else weight_of
        self._w = np.ones(venv.num_envs)

    def _refresh(self, idx: np.ndarray | None = None) -> None:
        rows = list(range(self.num_envs)) if idx is None else [int(i) for i in idx]
        self._w[rows] = self.weight_of(self.venv.get_attr("scenario", rows))

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._refresh()
        return obs

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        obs, rew, dones, infos = self.venv.step_wait()
        rew = rew * self._w
        if dones.any():
            self._refresh(np.flatnonzero(dones))
        return obs, rew, dones, infos


__all__ = ["ITAE_FLOOR", "NORMALISATIONS", "PlantWeights", "ScenarioRewardScale", "WeightOf",
           "base_itae", "by_name", "weights_of"]
