"""Residual RL: the agent corrects a base controller, a batch at a time.

The torque command of control period j is

    a_j = base(obs_j) + α · clip(a_RL, -1, 1)        (normalised by τ_max, then saturated)

where the base controller (one of :mod:`controllers`, or any
:class:`~controllers.base.Controller`) runs at the control sample time L on every period,
and the agent's residual a_RL is chosen every ``agent_period`` = k periods and held over
them.  With ``base=None`` the agent commands the torque directly (a_j = a_RL, held over
k periods: a frame-skipping torque agent).

:class:`AgentBatch` is the one implementation, batched over an
:class:`~schonflies_env.episode.EpisodeBatch`: the single environment runs it with
N = 1, the native vector environments with N sub-environments.  One agent step of the
batch is an inner loop of k control periods:

1. the base controller's ``predict`` on the batch's observations, with its memory
   (``state``; rows of new episodes start from ``initial_state``);
2. the sum with the held residual, one compiled control period of every episode that
   has not ended (an episode that ends inside the inner loop stops there, its later
   periods are skipped);
3. rewards summed over the periods, so the undiscounted return is still -ITAE.

The base is called exactly once per control period, on the observation of that period,
just as when it acts alone: with a_RL = 0 an episode is the base controller's own
episode, bit for bit (``tests/test_residual.py``).

Observation of the agent with a base: the environment's observation (25,) followed by
the base controller's normalised action for the coming period (4,), i.e. what the base
is about to command (obs[25:29]); without a base only the observation (25,).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers.base import Controller
from schonflies_env import observation as O
from schonflies_env.episode import FL_TERM, FL_TRUNC, EpisodeBatch
from schonflies_env.params import RobotParams, SimConfig
from schonflies_env.scenario import Scenario
from schonflies_env.simulator import NOISE_BLOCK

DEFAULT_AGENT_PERIOD = 10
"""chosen: k = 10 control periods, k L = 2 ms (500 Hz) at L = 0.2 ms, for an agent on a
base controller.  The reference's content lies below ~5 Hz (3 s quintic transfer) and the
fastest fault dynamics of the scenarios ramp in with 1/δ = 0.1 s (params.PAPER_FAULT_RATE)
or switch at 0.05-0.3 s (intermittent faults, scenario.RANDOM_RANGES): a 2 ms agent still
acts 25-50 times per fastest fault time constant, while an episode is 1,750 agent steps
instead of 17,500, a credit-assignment horizon an off-the-shelf agent can learn on, and
the network is evaluated at 500 Hz, a realistic rate for a learned outer loop on a
robot controller.  Without a base the default stays k = 1 (the agent is the controller)."""

DEFAULT_RESIDUAL_SCALE = 0.3
"""chosen: α = 0.3, i.e. a residual of at most ±9 N m at τ_max = 30 N m.  It covers the
largest additive fault of the random taxonomy (bias/intermittent up to 8 N m,
scenario.RANDOM_RANGES) so a residual alone can cancel what its base misses, and is ~10x
the arms' gravity torque (g_a ≈ 0.9 N m), while 70 % of the torque range stays with the
base, which keeps the authority for the reference's feed-forward and the paper's Eq. 44
fault (~23 N m peak, docs/paper.md §Torque limit)."""

DEFAULT_RESIDUAL_SCALE_TDE = 0.001
"""chosen (measured, docs/rl.md): α = 0.001 (±0.03 N m) on a time-delay base (ANFITSM-TDE,
Hsia's and Jin's TDC).  Their estimate Ĥ = τ_{t-L} - M̃ Θ̈_{t-L} (Eq. 34) is built from the
applied command, so a residual r acts as the acceleration r / M̃ = 333 rad/s² per N m
(M̃ = 0.003 kg m², Table II); with α = 0.3 a small random residual lost 16 of 16 episodes
within 0.1 s."""

BaseSpec = str | Controller | None


def resolve_base(base: BaseSpec, nominal: RobotParams, sim: SimConfig) -> Controller | None:
    """A base controller from a name of :data:`controllers.CONTROLLER_NAMES`, ``"none"``
    / None (no base), or a :class:`~controllers.base.Controller` (used as is)."""
    if base is None or (isinstance(base, str) and base == "none"):
        return None
    if isinstance(base, Controller):
        return base
    if isinstance(base, str):
        from controllers import CONTROLLER_NAMES, make_controller

        if base not in CONTROLLER_NAMES:
            raise ValueError(
                f"unknown base controller {base!r}; known: none, {', '.join(CONTROLLER_NAMES)}"
                " or a controllers.base.Controller instance"
            )
        return make_controller(base, nominal=nominal, sim=sim)
    raise TypeError(f"base must be a controller name, 'none' or a Controller, got "
                    f"{type(base).__name__}")


def _check_period(agent_period: int | None, has_base: bool) -> int:
    if agent_period is None:
        return DEFAULT_AGENT_PERIOD if has_base else 1
    if isinstance(agent_period, bool) or not isinstance(agent_period, (int, np.integer)):
        raise TypeError(f"agent_period must be an integer, got {agent_period!r}")
    if not 1 <= int(agent_period) <= NOISE_BLOCK:
        raise ValueError(f"agent_period must lie in [1, {NOISE_BLOCK}], got {agent_period}")
    return int(agent_period)


def default_residual_scale(base: Controller) -> float:
    """α for a base: :data:`DEFAULT_RESIDUAL_SCALE_TDE` on a time-delay controller,
    :data:`DEFAULT_RESIDUAL_SCALE` otherwise."""
    from controllers.tdc import TDEController

    return DEFAULT_RESIDUAL_SCALE_TDE if isinstance(base, TDEController) else \
        DEFAULT_RESIDUAL_SCALE


def _check_scale(residual_scale: float | None, base: Controller | None) -> float:
    has_base = base is not None
    if residual_scale is None:
        return default_residual_scale(base) if base is not None else 1.0
    if not has_base:
        raise ValueError("residual_scale needs a base controller (base='none' commands the "
                         "torque directly)")
    if isinstance(residual_scale, bool) or not isinstance(residual_scale, (int, float)) or \
            not math.isfinite(residual_scale) or residual_scale < 0.0:
        raise ValueError(f"residual_scale must be a finite number >= 0, got {residual_scale!r}")
    return float(residual_scale)


class AgentBatch:
    """N episodes as an agent sees them: a base controller at L, the agent every k periods.

    :param batch: the episodes (plant, reference, reward, termination).
    :param base: base controller, or None (the agent commands torque directly).
    :param agent_period: k, control periods per agent step (default
        :data:`DEFAULT_AGENT_PERIOD` with a base, 1 without).
    :param residual_scale: α (default :func:`default_residual_scale` of the base; only with
        a base).

    After :meth:`step`: ``obs`` (N, obs_dim), ``reward`` (N,), ``terminated``,
    ``truncated`` and the batch's per-period outputs of the last control period.
    If the base controller returns a non-finite command inside an agent step, the
    ``ValueError`` comes after the periods before it were stepped: reset the batch then.
    """

    def __init__(
        self,
        batch: EpisodeBatch,
        base: Controller | None = None,
        agent_period: int | None = None,
        residual_scale: float | None = None,
    ) -> None:
        if base is not None and not isinstance(base, Controller):
            raise TypeError(f"base must be a Controller or None, got {type(base).__name__}")
        self.batch = batch
        self.base = base
        self.n = batch.n
        self.agent_period = _check_period(agent_period, base is not None)
        self.residual_scale = _check_scale(residual_scale, base)
        if base is None:
            self.obs_dim = O.OBS_DIM
            self.obs = batch.obs  # the batch's own buffers: nothing copied per step
            self.reward = batch.out[:, 0]
            self.action = batch.action
        else:
            self.obs_dim = O.OBS_DIM + 4
            self.obs = np.zeros((self.n, self.obs_dim))
            self.reward = np.zeros(self.n)
            self.action = np.zeros((self.n, 4))  # a_RL
            self.base_state = base.initial_state(self.n)
            self.base_action = np.zeros((self.n, 4))
            self._res = np.zeros((self.n, 4))
        self._ended = batch.flags[:, FL_TERM:FL_TRUNC + 1]

    @property
    def terminated(self) -> np.ndarray:
        return self.batch.terminated

    @property
    def truncated(self) -> np.ndarray:
        return self.batch.truncated

    def reset(self, index: Sequence[int] | np.ndarray | None = None,
              scenarios: Sequence[Scenario] | None = None,
              seeds: Sequence[int | None] | None = None) -> np.ndarray:
        """Restart episodes (all, or ``index``; see :meth:`EpisodeBatch.reset`); the base
        controller's memory of those rows restarts.  Returns their agent observations."""
        b = self.batch
        b.reset(index, scenarios, seeds)
        idx = np.arange(self.n) if index is None else np.asarray(index, dtype=np.int64)
        if self.base is not None:
            state = self.base.initial_state(len(idx))
            ub, state = self.base.predict(b.obs[idx], state)
            self.base_state[idx] = state
            self.base_action[idx] = ub
            self.obs[idx, :O.OBS_DIM] = b.obs[idx]
            self.obs[idx, O.OBS_DIM:] = ub
        return self.obs[idx].copy()

    def step(self, action: np.ndarray | None = None) -> None:
        """One agent step (k control periods) of every episode.

        :param action: (N, 4) agent actions; None steps the ``action`` buffer in place.
        :raises ValueError: wrong shape or non-finite action (nothing changes).
        :raises RuntimeError: an episode has ended (reset it first).
        """
        if self.base is None:
            self.batch.step(action, self.agent_period)
            return
        if action is not None:
            a = np.asarray(action)
            if a.shape != (self.n, 4):
                raise ValueError(f"action must have shape ({self.n}, 4), got {a.shape}")
            self.action[:] = a
        if not np.isfinite(self.action).all():
            raise ValueError(f"action must be finite, got {self.action.tolist()}")
        if self._ended.any():
            raise RuntimeError("step() on an episode that has ended: call reset() first")
        b, base, ended = self.batch, self.base, self._ended
        res = np.clip(self.action, -1.0, 1.0, out=self._res)
        res *= self.residual_scale
        rew = self.reward
        rew[:] = 0.0
        ub, state = self.base_action, self.base_state
        k = self.agent_period
        for j in range(k):
            if j:
                ub, state = base.predict(b.obs, state)
            np.add(ub, res, out=b.action)
            b.step(None, 1, j > 0)
            rew += b.reward
            if j + 1 < k and ended.any(axis=1).all():
                break
        self.base_action, self.base_state = base.predict(b.obs, state)
        self.obs[:, :O.OBS_DIM] = b.obs
        self.obs[:, O.OBS_DIM:] = self.base_action


__all__ = ["DEFAULT_AGENT_PERIOD", "DEFAULT_RESIDUAL_SCALE", "DEFAULT_RESIDUAL_SCALE_TDE",
           "AgentBatch", "default_residual_scale", "resolve_base"]
