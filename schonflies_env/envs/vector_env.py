"""The native vector environment of SchonfliesFTC-v0: N episodes in one compiled batch.

``gym.make_vec("SchonfliesFTC-v0", num_envs=N)`` returns a :class:`SchonfliesFTCVectorEnv`
(registered as the spec's ``vector_entry_point``).  It steps N sub-environments with one
call of the same compiled kernel as the single environment
(:class:`~schonflies_env.task.episode.EpisodeBatch`; from 64 sub-environments on it uses the
threaded or the serial kernel, whichever is faster at the moment) and
the same residual core (:class:`~schonflies_env.envs.residual.AgentBatch`), so sub-environment
i with seed s_i reproduces ``gym.make("SchonfliesFTC-v0")`` reset with seed s_i,
episode after episode (``tests/test_vector_env.py``).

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

from schonflies_env.envs.env import (
    ScenarioSpec,
    attach_core,
    check_render_mode,
    check_scenario_spec,
    draw_episode,
    make_scenario,
    make_spaces,
    parse_reset_options,
    render_frame,
)
from schonflies_env.envs.residual import BaseSpec
from schonflies_env.robot.params import ERROR_BOUND, RobotParams, SimConfig
from schonflies_env.task.episode import OUT_INFO
from schonflies_env.task.trajectory import TrajectoryConfig

STEP_INFO_KEYS = ("torque", "fault_torque", "fault_active", "task_error")
END_INFO_KEYS = ("ITAE", "ITASE", "IASE", "lost")


def _specs(spec: ScenarioSpec | Sequence[ScenarioSpec], n: int) -> list[ScenarioSpec]:
    if isinstance(spec, (list, tuple)):
        if len(spec) != n:
            raise ValueError(f"one scenario per sub-environment: got {len(spec)} for {n}")
        specs = list(spec)
    else:
        specs = [spec] * n
    checked: set[int] = set()
    for s in specs:  # each distinct spec once (N copies of one spec are one check)
        if id(s) not in checked:
            check_scenario_spec(s)
            checked.add(id(s))
    return specs


class SchonfliesFTCVectorEnv(VectorEnv):
    """N sub-environments of SchonfliesFTC-v0 stepped by one compiled kernel.

    Arguments are those of :class:`~schonflies_env.envs.env.SchonfliesFTCEnv`, plus
    ``num_envs`` and ``parallel`` (True/False: threaded/serial kernel; None: the faster
    of the two from 64 sub-environments on, see :class:`EpisodeBatch`);
    ``scenario`` may be a list of N specs.  Spaces: ``single_action_space`` Box(-1, 1, (4,)),
    ``single_observation_space`` as the single environment's; batched ``(N, ·)``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30,
                "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: ScenarioSpec | Sequence[ScenarioSpec] = "paper",
        error_bound: float = ERROR_BOUND,
        reward_scale: float = 1.0,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        trajectory: TrajectoryConfig | None = None,
        render_mode: str | None = None,
        base: BaseSpec = "none",
        agent_period: int | None = None,
        residual_scale: float | None = None,
        effort_weight: float = 0.0,
        parallel: bool | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        check_render_mode(render_mode, self.metadata)
        n = int(num_envs)
        self.num_envs = n
        self.render_mode = render_mode
        self._scenario_specs = _specs(scenario, n)
        rng0 = np.random.default_rng(0)
        first = [make_scenario(s, rng0) for s in self._scenario_specs]
        attach_core(self, first, nominal, sim, trajectory, error_bound, reward_scale, parallel,
                    effort_weight, base, agent_period, residual_scale)
        self.single_action_space, self.single_observation_space = make_spaces(self._core,
                                                                              self.sim)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.metadata = dict(self.metadata)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._rng_seeds: list[int | None] = [None] * n
        self._started = False
        self._fig = None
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
    def scenarios(self) -> list:
        """The scenario of every sub-environment's current episode."""
        return list(self._batch.scenarios)

    @property
    def dt(self) -> float:
        """Simulated time of one step [s] (k L)."""
        return self.agent_period * self.sim.sample_time

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._rng_seeds[i] = seeding.np_random(None)
        return self._rngs[i]

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment (or those of ``options["reset_mask"]``).

        :param seed: None (keep each generator, unseeded on first use), an int s (sub-env
            i gets s + i) or a list of N ints/None.
        :param options: ``{"scenario": spec or list of N specs, "reset_mask": (N,) bool}``.
        """
        n = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        options = parse_reset_options(options)
        if mask is None:
            idx = np.arange(n)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a ({n},) bool array with at "
                                 f"least one True, got {mask!r}")
            idx = np.flatnonzero(mask)
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or a list of {n} seeds, got {seed!r}")
        if "scenario" in options:
            new = _specs(options["scenario"], n)
            for i in idx:
                self._scenario_specs[i] = new[i]
        for i in idx:
            if seeds[i] is not None:
                self._rngs[i], self._rng_seeds[i] = seeding.np_random(seeds[i])
        obs = self._reset_rows(idx)
        if mask is None:
            self._started = True
        info = self._reset_info(idx)
        if mask is not None:
            return self._core.obs.copy(), info
        return obs, info

    def _reset_rows(self, idx: np.ndarray) -> np.ndarray:
        drawn = [draw_episode(self._scenario_specs[i], self._rng(int(i))) for i in idx]
        return self._core.reset(idx, [d[0] for d in drawn], [d[1] for d in drawn])

    def _reset_info(self, idx: np.ndarray) -> dict[str, Any]:
        names = np.full(self.num_envs, None, dtype=object)
        mask = np.zeros(self.num_envs, dtype=bool)
        sc = self._batch.scenarios
        for i in idx:
            names[i] = sc[i].name
        mask[idx] = True
        return {"scenario": names, "_scenario": mask}

    def step(self, actions: np.ndarray):
        """One step of every sub-environment; ended ones restart in the same step."""
        if not self._started:
            raise RuntimeError("step() before reset(): call reset() first")
        core, b = self._core, self._batch
        core.step(actions)
        obs = core.obs.copy()
        rew = core.reward.copy()
        term = b.flags[:, 1] != 0
        trunc = b.flags[:, 2] != 0
        out = b.out[:, OUT_INFO].copy()
        step_info = {"torque": out[:, 4:8], "fault_torque": out[:, 8:12],
                     "fault_active": out[:, 12:16] != 0.0, "task_error": out[:, :4]}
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
        crit = b.criteria
        final_info: dict[str, Any] = {}
        for k in STEP_INFO_KEYS:
            v = np.zeros_like(step_info[k])
            v[idx] = step_info[k][idx]
            final_info[k] = v
            final_info["_" + k] = done.copy()
        for j, k in enumerate(("ITAE", "ITASE", "IASE")):
            v = np.zeros(self.num_envs)
            v[idx] = crit[idx, j]
            final_info[k] = v
            final_info["_" + k] = done.copy()
        lost = np.zeros(self.num_envs, dtype=bool)
        lost[idx] = term[idx]
        final_info["lost"] = lost
        final_info["_lost"] = done.copy()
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
        return tuple(render_frame(self, i) for i in range(self.num_envs))

    def render_env(self, index: int) -> np.ndarray:
        """The frame of sub-environment ``index``."""
        return render_frame(self, int(index))

    def close_extras(self, **kwargs: Any) -> None:
        self._fig = None


__all__ = ["SchonfliesFTCVectorEnv"]
