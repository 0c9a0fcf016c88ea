"""SB3's ``VecEnv`` over the native batch: SchonfliesFTC-v0 for stable-baselines3 without
one Python environment per sub-environment.

    from schonflies_env.envs.sb3 import SchonfliesSB3VecEnv
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    venv = VecMonitor(SchonfliesSB3VecEnv(num_envs=8, scenario="random", base="anfitsm"))
    PPO("MlpPolicy", venv).learn(100_000)

It drives a :class:`~schonflies_env.envs.vector_env.SchonfliesFTCVectorEnv` (same-step
autoreset, the one physics code path) and only changes the format to SB3's: ``step_wait``
returns ``(obs, rewards, dones, infos)`` with ``infos`` a list of N dicts; a sub-environment
that ended has its terminal observation in ``infos[i]["terminal_observation"]`` and its
end-of-episode info (``ITAE``, ``ITASE``, ``IASE``, ``lost`` and the last step's torques),
and every info carries ``"TimeLimit.truncated"`` (truncated and not terminated), as SB3's
``DummyVecEnv`` does.  The per-step physics info (torques, fault ground truth) is left out
of the other infos unless ``step_info=True`` (it costs a dict per sub-environment and step).
Episode returns and lengths for SB3's logger: wrap it in ``VecMonitor``.

``seed``/``set_options`` apply at the next ``reset`` (SB3's contract); both are checked
when given, and a ``reset`` that raises forgets them, so the next ``reset`` works.  The
constructor takes ``seed=`` too (the first reset's seeds).  ``get_attr`` /
``set_attr`` know the per-sub-environment attributes ``scenario`` (current
:class:`~schonflies_env.sim.scenario.Scenario`, read-only), ``scenario_spec`` (what the next
episodes draw from; settable per index), ``np_random`` and ``np_random_seed``; any other
attribute is the shared vector environment's (the same value for every index; setting it
needs all indices).  ``env_method("render")`` renders the given sub-environments; other
methods are the vector environment's, called once per index with ``index=i`` when they
accept it.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from schonflies_env.envs.core import (
    PER_ENV_ATTRS,
    RESET_INFO_KEYS,
    RESET_OPTIONS,
    STEP_INFO_KEYS,
    spec_list,
)
from schonflies_env.envs.vector_env import SchonfliesFTCVectorEnv
from schonflies_env.robot import validation as V


class SchonfliesSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over one :class:`SchonfliesFTCVectorEnv`.

    :param num_envs: number of sub-environments (ignored when ``vec_env`` is given).
    :param vec_env: an existing native vector environment to drive.
    :param step_info: put the per-step physics info into every sub-environment's info.
    :param kwargs: arguments of :class:`SchonfliesFTCVectorEnv` (scenario, base, ...).
    :param seed: as :meth:`seed` (sub-environment i is seeded seed + i at the first reset).
    """

    def __init__(self, num_envs: int = 1, vec_env: SchonfliesFTCVectorEnv | None = None,
                 step_info: bool = False, seed: int | None = None, **kwargs: Any) -> None:
        if vec_env is not None and kwargs:
            raise ValueError("pass either vec_env or the vector environment's arguments")
        if vec_env is not None and not isinstance(vec_env, SchonfliesFTCVectorEnv):
            raise TypeError(f"vec_env must be a SchonfliesFTCVectorEnv, got "
                            f"{type(vec_env).__name__}")
        step_info = V.flag(step_info, "step_info", ValueError)
        seed = V.env_seed(seed)
        self.venv = vec_env if vec_env is not None else SchonfliesFTCVectorEnv(num_envs,
                                                                               **kwargs)
        self.step_info = step_info
        self._actions: np.ndarray | None = None
        super().__init__(self.venv.num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        if seed is not None:
            self.seed(seed)

    # The SB3 contract ----------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seeds for the next reset: sub-environment i gets seed + i (checked now)."""
        if seed is not None:
            V.env_seed(seed)
        return list(super().seed(seed))

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next reset, one dict for all or a list of N (checked now:
        only ``scenario``, a valid spec)."""
        opts = [options or {}] * self.num_envs if not isinstance(options, list) else options
        if len(opts) != self.num_envs:
            raise ValueError(f"options must be a dict or a list of {self.num_envs} dicts, "
                             f"got {len(opts)}")
        for o in opts:
            if not isinstance(o, dict):
                raise TypeError(f"options must be dicts, got {type(o).__name__}")
            bad = [k for k in o if k not in RESET_OPTIONS]
            if bad:
                raise ValueError(f"unknown reset options {sorted(map(str, bad))}; "
                                 f"known: {list(RESET_OPTIONS)}")
            if "scenario" in o:
                spec_list(o["scenario"], 1)
        super().set_options(options)

    def reset(self) -> np.ndarray:
        n = self.num_envs
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options: dict[str, Any] = {}
        specs = [o.get("scenario") for o in self._options]
        try:
            bad = {k for o in self._options for k in o} - set(RESET_OPTIONS)
            if bad:
                raise ValueError(f"unknown reset options {sorted(bad)}; known: ['scenario']")
            if any(s is not None for s in specs):
                cur = self.venv.scenario_specs
                options["scenario"] = [cur[i] if specs[i] is None else specs[i]
                                       for i in range(n)]
            obs, info = self.venv.reset(seed=seeds, options=options)
        finally:  # used or rejected, the seeds and options are spent
            self._reset_seeds()
            self._reset_options()
        self.reset_infos = [{k: info[k][i] for k in RESET_INFO_KEYS} for i in range(n)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        obs, rew, term, trunc, info = self.venv.step(actions)
        dones = term | trunc
        n = self.num_envs
        if self.step_info:
            infos = [{k: info[k][i] for k in STEP_INFO_KEYS} for i in range(n)]
            for d in infos:
                d["TimeLimit.truncated"] = False
        else:
            infos = [{"TimeLimit.truncated": False} for _ in range(n)]
        if dones.any():
            fin = info["final_info"]
            for i in np.flatnonzero(dones):
                d = {k: fin[k][i] for k in STEP_INFO_KEYS}
                d["terminal_observation"] = info["final_obs"][i]
                d["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                infos[i] = d
                self.reset_infos[i] = {k: info[k][i] for k in RESET_INFO_KEYS}
        return obs, rew, dones, infos

    def close(self) -> None:
        self.venv.close()

    # Attributes and methods ------------------------------------------------------------
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = list(self._get_indices(indices))
        v = self.venv
        if attr_name == "scenario":
            sc = v.scenarios
            return [sc[i] for i in idx]
        if attr_name == "scenario_spec":
            specs = v.scenario_specs
            return [specs[i] for i in idx]
        if attr_name == "np_random":
            rngs = v.np_random
            return [rngs[i] for i in idx]
        if attr_name == "np_random_seed":
            return [v.np_random_seed[i] for i in idx]
        value = getattr(v, attr_name)  # AttributeError as SB3 expects for a missing one
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        idx = list(self._get_indices(indices))
        if attr_name == "scenario_spec":
            self.venv.set_scenario_spec(value, idx)
            return
        if attr_name in PER_ENV_ATTRS:
            raise AttributeError(f"{attr_name!r} is read-only; set 'scenario_spec' for the "
                                 "next episodes")
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(f"{attr_name!r} is shared by every sub-environment: set it for "
                             "all indices")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        idx = list(self._get_indices(indices))
        if method_name == "render":
            return [self.venv.render_env(i) for i in idx]
        if method_name == "get_wrapper_attr":
            return self.get_attr(method_args[0], idx)
        method = getattr(self.venv, method_name)
        if "index" in inspect.signature(method).parameters:
            return [method(*method_args, index=i, **method_kwargs) for i in idx]
        return [method(*method_args, **method_kwargs) for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        """No sub-environment is a gym.Env, so none is wrapped (use VecMonitor)."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return [self.venv.render_env(i) for i in range(self.num_envs)]


__all__ = ["SchonfliesSB3VecEnv"]
