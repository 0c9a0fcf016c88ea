"""The native vector environment of SchonfliesFTC-v0: N episodes in one compiled batch.

``gym.make_vec("SchonfliesFTC-v0", num_envs=N)`` returns a :class:`SchonfliesFTCVectorEnv`
(registered as the spec's ``vector_entry_point``).  It steps N sub-environments with one
call of the same compiled kernel as the single environment
(:class:`~schonflies_env.task.episode.EpisodeBatch`; from 64 sub-environments on it uses the
threaded or the serial kernel, whichever is faster at the moment) and
the same residual core (:class:`~schonflies_env.envs.residual.AgentBatch`), so sub-environment
i with seed s_i reproduces ``gym.make("SchonfliesFTC-v0")`` reset with seed s_i,
episode after episode (``tests/envs/test_vector_env.py``).

Each sub-environment has its own ``np_random`` (seeded ``seed + i`` by
``reset(seed=seed)``, as Gymnasium's vector environments do) and its own scenario
(``scenario=`` one spec for all, or a list of N specs; ``reset(options={"scenario": ...})``
likewise).

Autoreset: **same-step** (``metadata["autoreset_mode"] = AutoresetMode.SAME_STEP``).  When a
sub-environment ends, ``step`` returns the first observation of its next episode, its
terminal observation in ``info["final_obs"][i]`` and its last step's info (with ITAE,
ITASE, IASE, lost) in ``info["final_info"]`` (masks ``info["_final_obs"]``,
``info["final_info"]["_ITAE"]``, ...), the reset info (``scenario``) in ``info``, exactly
the layout of Gymnasium's ``SyncVectorEnv(..., autoreset_mode=SAME_STEP)``.  The reward,
terminated and truncated of that step are the ended episode's.  Same-step is also what
SB3 expects, so :mod:`schonflies_env.envs.sb3` adds nothing but the format.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from schonflies_env.envs.config import EnvConfig, config_signature
from schonflies_env.envs.core import (
    END_INFO_KEYS,
    PER_ENV_ATTRS,
    RESET_INFO_KEYS,
    STEP_INFO_KEYS,
    CoreViews,
    EnvCore,
    check_render_mode,
    reset_info,
    vector_seeds,
)
from schonflies_env.sim.scenario import Scenario, ScenarioSpec


class SchonfliesFTCVectorEnv(CoreViews, VectorEnv):
    """N sub-environments of SchonfliesFTC-v0 stepped by one compiled kernel.

    Arguments are those of :class:`~schonflies_env.envs.env.SchonfliesFTCEnv` (the fields of
    :class:`~schonflies_env.envs.config.EnvConfig`, as keywords or one ``config``, and
    ``render_mode``), plus ``num_envs`` and ``parallel`` (True/False: threaded/serial
    kernel; None: the faster of the two from 64 sub-environments on, see
    :class:`EpisodeBatch`); ``scenario`` may be a list of N specs.  Spaces:
    ``single_action_space`` Box(-1, 1, (4,)), ``single_observation_space`` as the single
    environment's; batched ``(N, ·)``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30,
                "autoreset_mode": AutoresetMode.SAME_STEP}

    @config_signature
    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *,
                 render_mode: str | None = None, parallel: bool | None = None,
                 **kwargs: Any) -> None:
        check_render_mode(render_mode, self.metadata)
        config = EnvConfig.from_kwargs(kwargs, config, f"{type(self).__name__}.__init__",
                                       ("num_envs", "render_mode", "parallel"))
        self.core = EnvCore(num_envs, config, parallel)
        n = self.core.n
        self.num_envs = n
        self.render_mode = render_mode
        self.single_action_space = self.core.action_space
        self.single_observation_space = self.core.observation_space
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.metadata = dict(self.metadata)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._rng_seeds: list[int | None] = [None] * n
        self._started = False
        self._all_true = np.ones(n, dtype=bool)  # the masks of a step where nothing ended
        self._all_true.setflags(write=False)  # shared between steps: read-only

    # Gymnasium's VectorEnv API ------------------------------------------------------
    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """The sub-environments' generators (created unseeded on first use)."""
        return tuple(self._rng(i) for i in range(self.num_envs))

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        return tuple(self._rng_seeds)

    @property
    def scenarios(self) -> list[Scenario]:
        """The scenario of every sub-environment's current episode."""
        return self.core.scenarios

    @property
    def scenario_specs(self) -> tuple[ScenarioSpec, ...]:
        """What each sub-environment's next episodes draw from."""
        return self.core.scenario_specs

    def set_scenario_spec(self, spec: ScenarioSpec, indices: Sequence[int] | None = None) -> None:
        """Sub-environments ``indices`` (default all) draw from ``spec`` from their next
        reset on; checked now (ScenarioError)."""
        idx = range(self.num_envs) if indices is None else indices
        self.core.set_scenario_spec(list(idx), spec)

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._rng_seeds[i] = seeding.np_random(None)
        return self._rngs[i]  # type: ignore[return-value]

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment (or those of ``options["reset_mask"]``).  Everything
        is checked before anything changes: a reset that raises leaves the environment as
        it was (and able to reset).

        :param seed: None (keep each generator, unseeded on first use), an int s (sub-env
            i gets s + i) or a list of N ints/None.
        :param options: ``{"scenario": spec or list of N specs, "reset_mask": (N,) bool}``.
        """
        n = self.num_envs
        core = self.core
        opts = core.parse_reset_options(options, vector=True)
        seeds = vector_seeds(seed, n)
        mask = opts["reset_mask"]
        idx = np.arange(n) if mask is None else mask
        specs = core.scenario_specs if "scenario" not in opts else opts["scenario"]
        rngs: dict[int, tuple[np.random.Generator, int | None]] = {}
        saved = {}
        for i in map(int, idx):
            if seeds[i] is not None:
                rngs[i] = seeding.np_random(seeds[i])
            elif self._rngs[i] is not None:
                rngs[i] = (self._rngs[i], self._rng_seeds[i])  # type: ignore[assignment]
                saved[i] = self._rngs[i].bit_generator.state  # type: ignore[union-attr]
            else:
                rngs[i] = seeding.np_random(None)
        try:
            scenarios, noise_seeds = core.draw([specs[i] for i in idx],
                                               [rngs[int(i)][0] for i in idx])
        except BaseException:
            for i, st in saved.items():
                rngs[i][0].bit_generator.state = st
            raise
        for i, (rng, rs) in rngs.items():
            self._rngs[i], self._rng_seeds[i] = rng, rs
        obs = core.commit(None if mask is None else idx, scenarios, noise_seeds,
                          [specs[i] for i in idx] if "scenario" in opts else None)
        if mask is None:
            self._started = True
            return obs, self._reset_info(idx)
        return core.obs.copy(), self._reset_info(idx)

    def _reset_rows(self, idx: np.ndarray) -> np.ndarray:
        specs = self.core.scenario_specs
        scenarios, seeds = self.core.draw([specs[i] for i in idx],
                                          [self._rng(int(i)) for i in idx])
        return self.core.commit(idx, scenarios, seeds)

    def _reset_info(self, idx: np.ndarray) -> dict[str, Any]:
        """The reset info of rows ``idx`` in Gymnasium's vector layout (object arrays of
        :func:`~schonflies_env.envs.core.reset_info`'s values, ``_key`` masks)."""
        out: dict[str, Any] = {}
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[idx] = True
        sc = self.core.scenarios
        for k in RESET_INFO_KEYS:
            out[k] = np.full(self.num_envs, None, dtype=object)
            out["_" + k] = mask.copy()
        for i in idx:
            for k, v in reset_info(sc[int(i)]).items():
                out[k][i] = v
        return out

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """One value per sub-environment, as ``SyncVectorEnv.get_attr``: ``scenario`` (the
        drawn :class:`~schonflies_env.sim.scenario.Scenario` of each), ``scenario_spec``,
        ``np_random``, ``np_random_seed``; any other attribute is shared (repeated)."""
        if name == "scenario":
            return tuple(self.scenarios)
        if name in PER_ENV_ATTRS:
            plural = {"scenario_spec": "scenario_specs"}.get(name, name)
            return tuple(getattr(self, plural))
        value = getattr(self, name)
        return tuple(value for _ in range(self.num_envs))

    def step(self, actions: np.ndarray):
        """One step of every sub-environment; ended ones restart in the same step."""
        if not self._started:
            raise RuntimeError("step() before reset(): call reset() first")
        core = self.core
        core.step(actions)
        obs = core.obs.copy()
        rew = core.reward.copy()
        term = core.terminated
        trunc = core.truncated
        step_info = core.step_info()
        done = term | trunc
        if not done.any():
            info: dict[str, Any] = dict(step_info)
            for k in STEP_INFO_KEYS:
                info["_" + k] = self._all_true
            return obs, rew, term, trunc, info
        idx = np.flatnonzero(done)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in idx:
            final_obs[i] = obs[i].copy()
        final_info: dict[str, Any] = {}
        for k in STEP_INFO_KEYS:
            v = np.zeros_like(step_info[k])
            v[idx] = step_info[k][idx]
            final_info[k] = v
            final_info["_" + k] = done.copy()
        new_obs = self._reset_rows(idx)
        obs[idx] = new_obs
        live = ~done
        info = {}
        for k in STEP_INFO_KEYS:
            v = step_info[k]
            v[idx] = 0
            info[k] = v
            info["_" + k] = live.copy()
        info.update(self._reset_info(idx))
        info["final_obs"] = final_obs
        info["_final_obs"] = done.copy()
        info["final_info"] = final_info
        info["_final_info"] = done.copy()
        return obs, rew, term, trunc, info

    def render(self) -> tuple[np.ndarray, ...] | None:
        """rgb_array: one frame per sub-environment (see SchonfliesFTCEnv.render)."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self.core.render(i) for i in range(self.num_envs))

    def render_env(self, index: int) -> np.ndarray:
        """The frame of sub-environment ``index``."""
        return self.core.render(int(index))

    def close_extras(self, **kwargs: Any) -> None:
        self.core.close()


__all__ = ["END_INFO_KEYS", "STEP_INFO_KEYS", "SchonfliesFTCVectorEnv"]
