"""Residual agents: their input features, construction from a config, and scored episodes.

Shared by ``train.py`` (training, the evaluation callback) and :mod:`baselines.score`
(held-out scoring), so an agent is trained and scored on exactly the same environment.

* :class:`ResidualFeatures` — the agent's view of the observation, computed inside the
  policy (an SB3 features extractor), so a saved model consumes the environment's own
  observation and needs no wrapper to be replayed.
* :func:`env_kwargs_from_config` — YAML ``env_kwargs`` to ``gym.make`` keyword arguments.
* :class:`StackedResidualFeatures` — the same features of each of the last n observations
  (a frame-stacked agent, SB3's ``VecFrameStack`` at training); the stacking inside
  ``predict`` at scoring time is the engine's :class:`~baselines.engine.policies.FrameStacked`
  (the stack is the policy's ``state``).
* :func:`env_policy` — anything with SB3's ``predict`` as the engine's policy on the
  environment a ``gym.make`` env was made with (what :mod:`baselines.score` scores through
  :func:`baselines.engine.evaluate`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import TQC, RecurrentPPO
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

import schonflies_env  # noqa: F401  (registers the environment)
from baselines.engine.policies import FrameStacked, Policy
from baselines.engine.records import EpisodeRecord
from schonflies_env import ENV_ID
from schonflies_env.envs.residual import BaseAlone
from schonflies_env.robot.params import ERROR_BOUND as DEFAULT_ERROR_BOUND
from schonflies_env.robot.params import SimConfig
from schonflies_env.task import observation as O
from schonflies_env.task.trajectory import TrajectoryConfig


class _PolicyWarmup:
    """Off-policy warm-up on the policy, not on uniform actions.

    SB3 fills the replay buffer with uniformly random actions for the first
    ``learning_starts`` steps.  For a residual that is a ±α random torque every agent
    step, which throws a base controller off its reference (on ANFITSM-TDE a residual r
    acts as the acceleration r / M̃, Eq. 34-35) and fills the buffer with states the
    trained agent never visits.  Here the warm-up acts with the policy as it is — the
    zero-initialised residual plus its exploration noise (SAC's σ, TD3's action noise),
    i.e. the base controller, slightly perturbed — while the gradient updates still wait
    for ``learning_starts`` (so the critic sees data before the actor follows it).
    """

    def _sample_action(self, learning_starts: int, action_noise: Any = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        return super()._sample_action(0, action_noise, n_envs)  # type: ignore[misc]


class ResidualSAC(_PolicyWarmup, SAC):
    """SAC with the policy warm-up of :class:`_PolicyWarmup`."""


class ResidualTD3(_PolicyWarmup, TD3):
    """TD3 with the policy warm-up of :class:`_PolicyWarmup`."""


class ResidualTQC(_PolicyWarmup, TQC):
    """TQC (sb3-contrib: SAC with a distributional critic whose top quantiles are dropped
    from the target, against SAC's overestimation) with the policy warm-up of
    :class:`_PolicyWarmup`."""


ALGOS: dict[str, type[BaseAlgorithm]] = {"sac": ResidualSAC, "td3": ResidualTD3,
                                         "tqc": ResidualTQC, "ppo": PPO,
                                         "recurrentppo": RecurrentPPO}
"""The algorithms ``train.py`` trains and :mod:`baselines.score` loads (RecurrentPPO:
sb3-contrib's PPO with an LSTM policy, ``MlpLstmPolicy``; TQC: sb3-contrib's)."""
OFF_POLICY = ("sac", "td3", "tqc")
"""The algorithms with a replay buffer (checkpointed beside the model)."""

ERROR_SCALE = 1e-3
"""chosen: e_0 = 1 mrad, the knee of the log-compressed joint error feature: ANFITSM-TDE
tracks to ~1e-4..1e-3 rad, CTC to ~1e-2 rad, the loss bound is 0.2 rad; sign(e)
log(1 + |e|/e_0) maps that range to ~0.1..5.3, so both small and large errors are
resolved by one network input."""
RATE_ERROR_SCALE = 1e-2
"""chosen: ė_0 = 10 mrad/s, the knee of the rate-error feature (≈ e_0 times the ~10 rad/s
bandwidth of the base loops; above the 2e-3 rad/s rate noise of the scenarios)."""
TIME_SCALE = TrajectoryConfig().duration
"""t / 3.5 s, the default episode length (TrajectoryConfig: 0.25 + 3 + 0.25 s)."""
TAU_SCALE = SimConfig().tau_max
"""τ_prev / τ_max with the default τ_max = 30 N m (SimConfig)."""
ERROR_BOUND = DEFAULT_ERROR_BOUND
"""e / 0.2 rad: the linear error relative to the environment's default loss bound."""
RATE_SCALE = 10.0
"""chosen: ė / 10 rad/s, a linear rate error that is O(1) only near loss."""


def _signed_log(x: th.Tensor, scale: float) -> th.Tensor:
    return th.sign(x) * th.log1p(th.abs(x) / scale)


class ResidualFeatures(BaseFeaturesExtractor):
    """The agent's features of the observation (see :mod:`schonflies_env.task.observation`).

    Tracking error and rate error, log-compressed (:data:`ERROR_SCALE`,
    :data:`RATE_ERROR_SCALE`) and linear (:data:`ERROR_BOUND`, :data:`RATE_SCALE`); the
    reference Θ_d, Θ̇_d, Θ̈_d (already O(1) rad, rad/s, rad/s² on the default reference);
    t / 3.5 s; τ_{t-L} / τ_max and, in residual mode, the base's coming normalised action
    (obs[25:29]).  No parameters: a fixed,
    documented transform, identical at training and scoring time.
    """

    def __init__(self, observation_space: spaces.Box) -> None:
        dim = int(observation_space.shape[0])
        if dim not in (O.OBS_DIM, O.OBS_DIM + 4):
            raise ValueError(f"ResidualFeatures needs a ({O.OBS_DIM},) or ({O.OBS_DIM + 4},) "
                             f"observation, got {observation_space.shape}")
        super().__init__(observation_space, features_dim=dim + 8)
        self._has_base = dim == O.OBS_DIM + 4

    def forward(self, obs: th.Tensor) -> th.Tensor:
        e = obs[:, O.THETA] - obs[:, O.THETA_D]
        ed = obs[:, O.THETA_DOT] - obs[:, O.THETA_DOT_D]
        parts = [
            _signed_log(e, ERROR_SCALE),
            _signed_log(ed, RATE_ERROR_SCALE),
            e / ERROR_BOUND,
            ed / RATE_SCALE,
            obs[:, O.THETA_D],
            obs[:, O.THETA_DOT_D],
            obs[:, O.THETA_DDOT_D],
            obs[:, O.TIME:O.TIME + 1] / TIME_SCALE,
            obs[:, O.TAU_PREV] / TAU_SCALE,
        ]
        if self._has_base:
            parts.append(obs[:, O.OBS_DIM:O.OBS_DIM + 4])
        return th.cat(parts, dim=1)


def _frame_dim(dim: int) -> int:
    """The single observation's length inside a stack of ``dim`` numbers."""
    for d in (O.OBS_DIM + 4, O.OBS_DIM):
        if dim % d == 0:
            return d
    raise ValueError(f"a stack of ({O.OBS_DIM},) or ({O.OBS_DIM + 4},) observations, got "
                     f"({dim},)")


class StackedResidualFeatures(BaseFeaturesExtractor):
    """:class:`ResidualFeatures` of each of the n observations of a frame stack (oldest
    first, SB3's ``VecFrameStack`` on a flat observation), concatenated: the same fixed
    transform per frame, so a stacked agent sees what an MLP agent sees, n times."""

    def __init__(self, observation_space: spaces.Box) -> None:
        dim = int(observation_space.shape[0])
        self.frame = _frame_dim(dim)
        self.n_stack = dim // self.frame
        one = spaces.Box(-np.inf, np.inf, (self.frame,), dtype=np.float32)
        inner = ResidualFeatures(one)
        super().__init__(observation_space, features_dim=inner.features_dim * self.n_stack)
        self.inner = inner

    def forward(self, obs: th.Tensor) -> th.Tensor:
        n = obs.shape[0]
        frames = obs.reshape(n * self.n_stack, self.frame)
        return self.inner(frames).reshape(n, -1)


def env_kwargs_from_config(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """``gym.make`` keyword arguments from a YAML ``env_kwargs`` mapping.

    ``trajectory`` may be a mapping of :class:`TrajectoryConfig` fields (lists become
    tuples); every other key is passed through unchanged.
    """
    kw = dict(env_kwargs or {})
    traj = kw.get("trajectory")
    if isinstance(traj, dict):
        kw["trajectory"] = TrajectoryConfig(**{k: tuple(v) if isinstance(v, list) else v
                                               for k, v in traj.items()})
    elif traj is not None and not isinstance(traj, TrajectoryConfig):
        raise TypeError(f"env_kwargs.trajectory must be a mapping or TrajectoryConfig, got "
                        f"{type(traj).__name__}")
    return kw


def make_env(base: str, env_kwargs: dict[str, Any] | None = None, **override: Any) -> gym.Env:
    """``gym.make(ENV_ID, base=base, **env_kwargs)`` (YAML kwargs converted)."""
    kw = env_kwargs_from_config(env_kwargs)
    kw.update(override)
    return gym.make(ENV_ID, base=base, **kw)


def env_policy(policy: Any, env: gym.Env, name: str = "agent") -> Policy:
    """``policy`` (SB3's ``predict``) as the engine's :class:`~baselines.engine.Policy` on
    the environment ``env`` was made with (its base, agent period, residual scale,
    injection, residual filter, reward scale and error bound)."""
    core = env.unwrapped.core
    ag = core.agents
    kw: dict[str, Any] = {"reward_scale": float(core.batch.reward_scale),
                          "error_bound": float(core.batch.error_bound)}
    if ag.base is not None:
        kw.update(base=ag.base, agent_period=ag.agent_period,
                  residual_scale=ag.residual_scale, injection=ag.injection,
                  residual_filter=ag.residual_filter)
    return Policy(name, name, "residual" if ag.base is not None else "python", policy, kw)


def summary(results: Sequence[EpisodeRecord]) -> dict[str, float]:
    """Mean ITAE* (all), mean ITAE (finished episodes), number lost."""
    done = [r.itae for r in results if not r.lost]
    return {
        "mean_itae_charged": float(np.mean([r.itae_star for r in results])),
        "mean_itae_finished": float(np.mean(done)) if done else math.nan,
        "n_lost": int(sum(r.lost for r in results)),
        "n": len(results),
    }


__all__ = [
    "ALGOS",
    "OFF_POLICY",
    "BaseAlone",
    "FrameStacked",
    "env_policy",
    "ResidualFeatures",
    "StackedResidualFeatures",
    "env_kwargs_from_config",
    "make_env",
    "summary",
]
