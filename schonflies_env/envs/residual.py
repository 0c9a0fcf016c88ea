"""Residual RL: the agent corrects a base controller, a batch at a time.

The agent's residual enters at one of two injection points (``injection``):

* ``"torque"`` — added to the base's normalised command of control period j,

      a_j = base(obs_j) + α · clip(a_RL, -1, 1)      (normalised by τ_max, then saturated)

* ``"acceleration"`` — for a base whose law has an acceleration command (the time-delay
  bases, Eq. 35's v), added to that command inside the law,

      a_j = base(obs_j; v ← v + α · clip(a_RL, -1, 1))        (α in rad/s²)

  through the base's ``predict(..., accel_offset=rows)`` (see :class:`AccelerationBase`;
  the derivation of what it does on a TDE base is in ``controllers/tdc.py``).

Optionally (``residual_filter`` = T_f > 0 s) the residual is low-passed per control period
before it enters, f_j = f_{j-1} + β (α clip(a_RL) - f_{j-1}) with β = 1 - exp(-L / T_f)
(f = 0 at an episode's start): a held residual that jumps every agent step then moves the
command by at most β of the jump per period.

where the base controller (a registered controller's name, or any
:class:`BasePolicy`) runs at the control sample time L on every period,
and the agent's residual a_RL is chosen every ``agent_period`` = k periods and held over
them.  With ``base=None`` the agent commands the torque directly (a_j = a_RL, held over
k periods: a frame-skipping torque agent).

:class:`AgentBatch` is the one implementation, batched over an
:class:`~schonflies_env.task.episode.EpisodeBatch`: the single environment runs it with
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
episode, bit for bit (``tests/envs/test_residual.py``).

Observation of the agent with a base: the environment's observation (25,) followed by
the base controller's normalised action for the coming period (4,), i.e. what the base
is about to command (obs[25:29]); without a base only the observation (25,).  With the
acceleration injection that is the base's command without the offset (the agent's next
a_RL is not known yet); the first period of the agent step then recomputes the base's
command from the same memory with the offset (``predict`` never modifies the memory it is
given), so the base still advances its memory exactly once per control period.

:class:`BaseAlone` is the zero residual as a policy (SB3's ``predict``): scored with
``evaluate_policy`` on a residual environment it is the base controller alone, on the same
environment, scenarios and seeds as a trained agent.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from schonflies_env.robot import validation as V
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.plant import NOISE_BLOCK
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O
from schonflies_env.task.episode import (
    FL_TERM,
    FL_TRUNC,
    EpisodeBatch,
)

DEFAULT_AGENT_PERIOD = 10
"""chosen: k = 10 control periods, k L = 2 ms (500 Hz) at L = 0.2 ms, for an agent on a
base controller.  The reference's content lies below ~5 Hz (3 s quintic transfer) and the
fastest fault dynamics of the scenarios ramp in with 1/δ = 0.1 s (params.PAPER_FAULT_RATE)
or switch at 0.05-0.3 s (intermittent faults, scenario.RANDOM_RANGES): a 2 ms agent still
acts 25-50 times per fastest fault time constant, while an episode is 1,750 agent steps
instead of 17,500, a credit-assignment horizon an off-the-shelf agent can learn on, and
the network is evaluated at 500 Hz, a realistic rate for a learned outer loop on a
robot controller.  Without a base the default stays k = 1 (the agent is the controller)."""

@runtime_checkable
class BasePolicy(Protocol):
    """What the residual core needs of a base controller (every ``controllers.Controller``
    is one): SB3's ``predict`` on a batch with its memory, fresh memory for n episodes,
    and the default scale α of a residual on it."""

    default_residual_scale: float

    def initial_state(self, n: int) -> np.ndarray: ...

    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]: ...


@runtime_checkable
class AccelerationBase(Protocol):
    """A base controller that takes the acceleration injection: its law has an acceleration
    command v (rad/s²) and ``predict(..., accel_offset=rows)`` adds ``rows`` (N, 4) to it
    inside the law; ``default_accel_scale`` is α's default in rad/s²."""

    default_accel_scale: float

    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None, deterministic: bool = True,
                accel_offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]: ...


INJECTIONS = ("torque", "acceleration")
"""Where the agent's residual enters (module docstring)."""


def default_injection(base: BasePolicy | None) -> str:
    """The injection point a base gets when none is asked for: its ``default_injection``
    attribute if it has one, else ``"torque"``."""
    inj = getattr(base, "default_injection", "torque") if base is not None else "torque"
    return str(inj)


BaseSpec = str | BasePolicy | None

BASE_FACTORY_GROUP = "schonflies_ftc.base_factory"
"""The entry-point group through which a package gives the env layer its factory of base
controllers by name, ``function(name, nominal=..., sim=...)``: the env layer never imports
the controllers; this project's pyproject.toml declares ``controllers.registry:make_controller``.
:func:`set_base_factory` sets one directly (it wins over the entry points)."""
_FACTORY: list = []


def set_base_factory(factory: Any) -> None:
    """The function that builds a base controller from a name (the hook this layer owns)."""
    if not callable(factory):
        raise TypeError(f"a base factory must be callable, got {type(factory).__name__}")
    _FACTORY[:] = [factory]


def _factory():
    if not _FACTORY:
        from importlib.metadata import entry_points

        eps = sorted(entry_points(group=BASE_FACTORY_GROUP), key=lambda e: e.name)
        if not eps:
            raise ValueError(f"no base-controller factory: install a package that declares "
                             f"the entry point group {BASE_FACTORY_GROUP!r} (this project's "
                             "does), or call set_base_factory()")
        _FACTORY.append(eps[0].load())
    return _FACTORY[0]


def check_base_gains(gains: object, base: BaseSpec) -> dict[str, float]:
    """``base_gains``: None or a mapping of gain name -> finite number, only with a base
    given by name (an instance carries its own gains)."""
    if gains is None:
        return {}
    if not isinstance(gains, Mapping) or not all(isinstance(k, str) for k in gains):
        raise ValueError(f"base_gains must be a mapping of gain name -> number, got "
                         f"{type(gains).__name__}")
    if not isinstance(base, str) or base == "none":
        raise ValueError("base_gains needs a base controller given by name (an instance "
                         "carries its own gains; base='none' has none)")
    return {k: V.real(v, f"base_gains.{k}", error=ValueError) for k, v in gains.items()}


def resolve_base(base: BaseSpec, nominal: RobotParams, sim: SimConfig,
                 gains: Mapping[str, float] | None = None) -> BasePolicy | None:
    """A base controller from a registered name (:func:`controllers.registry.names`) with
    the project's gains, or ``gains`` over them (``base_gains``: e.g. the gains an agent was
    trained on, pinned in its run); ``"none"`` / None (no base), or a :class:`BasePolicy`
    (used as is)."""
    gains = check_base_gains(gains, base)
    if base is None or (isinstance(base, str) and base == "none"):
        return None
    if isinstance(base, str):
        try:
            return _factory()(base, nominal=nominal, sim=sim, **gains)
        except ValueError as err:
            if gains:
                raise ValueError(f"base {base!r} with base_gains {gains}: {err}") from None
            raise ValueError(f"unknown base controller {base!r} ({err}); or 'none', or a "
                             "controller instance") from None
    if isinstance(base, BasePolicy):
        return base
    raise TypeError(f"base must be a controller name, 'none' or a controller with predict, "
                    f"initial_state and default_residual_scale, got {type(base).__name__}")


def _check_period(agent_period: int | None, has_base: bool) -> int:
    if agent_period is None:
        return DEFAULT_AGENT_PERIOD if has_base else 1
    return V.integer(agent_period, "agent_period", lo=1, hi=NOISE_BLOCK, error=ValueError)


def _check_injection(injection: str | None, base: BasePolicy | None) -> str:
    if injection is None:
        return default_injection(base)
    if not isinstance(injection, str) or injection not in INJECTIONS:
        raise ValueError(f"injection must be one of {INJECTIONS}, got {injection!r}")
    if base is None:
        raise ValueError("injection needs a base controller (base='none' commands the "
                         "torque directly)")
    if injection == "acceleration" and not hasattr(base, "default_accel_scale"):
        raise ValueError(f"injection='acceleration' needs a base whose law has an "
                         f"acceleration command (a time-delay base: predict(..., "
                         f"accel_offset=...) and default_accel_scale); "
                         f"{type(base).__name__} has none")
    return injection


def _check_scale(residual_scale: float | None, base: BasePolicy | None,
                 injection: str = "torque") -> float:
    has_base = base is not None
    if residual_scale is None:
        if base is None:
            return 1.0
        if injection == "acceleration":
            return float(base.default_accel_scale)  # type: ignore[attr-defined]
        return float(base.default_residual_scale)
    if not has_base:
        raise ValueError("residual_scale needs a base controller (base='none' commands the "
                         "torque directly)")
    return V.real(residual_scale, "residual_scale", lo=0.0, error=ValueError)


MAX_RESIDUAL_FILTER = 10.0
"""chosen: the largest low-pass time constant accepted [s] (episodes last 3.5 s)."""


def _check_filter(residual_filter: float | None, base: BasePolicy | None) -> float:
    if residual_filter is None or residual_filter == 0:
        return 0.0
    if base is None:
        raise ValueError("residual_filter needs a base controller (base='none' commands the "
                         "torque directly)")
    return V.real(residual_filter, "residual_filter", lo=0.0, hi=MAX_RESIDUAL_FILTER,
                  error=ValueError)


class AgentBatch:
    """N episodes as an agent sees them: a base controller at L, the agent every k periods.

    :param batch: the episodes (plant, reference, reward, termination).
    :param base: base controller, or None (the agent commands torque directly).
    :param agent_period: k, control periods per agent step (default
        :data:`DEFAULT_AGENT_PERIOD` with a base, 1 without).
    :param residual_scale: α (default: the base's ``default_residual_scale``, normalised
        torque, or with the acceleration injection its ``default_accel_scale`` in rad/s²;
        only with a base).
    :param injection: ``"torque"`` or ``"acceleration"`` (module docstring; default
        :func:`default_injection` of the base).
    :param residual_filter: T_f [s] of the residual's low pass (0: none; module docstring).

    After :meth:`step`: ``obs`` (N, obs_dim), ``reward`` (N,), ``terminated``,
    ``truncated`` and the batch's per-period outputs of the last control period.
    If the base controller returns a non-finite command inside an agent step, the
    ``ValueError`` comes after the periods before it were stepped: reset the batch then.
    """

    def __init__(
        self,
        batch: EpisodeBatch,
        base: BasePolicy | None = None,
        agent_period: int | None = None,
        residual_scale: float | None = None,
        injection: str | None = None,
        residual_filter: float | None = None,
    ) -> None:
        if base is not None and not isinstance(base, BasePolicy):
            raise TypeError(f"base must be a BasePolicy or None, got {type(base).__name__}")
        self.batch = batch
        self.base = base
        self.n = batch.n
        self.agent_period = _check_period(agent_period, base is not None)
        self.injection = _check_injection(injection, base)
        self.residual_scale = _check_scale(residual_scale, base, self.injection)
        self.residual_filter = _check_filter(residual_filter, base)
        self._beta = (1.0 - float(np.exp(-batch.sim.sample_time / self.residual_filter))
                      if self.residual_filter > 0 else 1.0)
        if base is None:
            self.obs_dim = O.OBS_DIM
            self._bind_views()
        else:
            self.obs_dim = O.OBS_DIM + 4
            self.obs = np.zeros((self.n, self.obs_dim))
            self.reward = np.zeros(self.n)
            self.action = np.zeros((self.n, 4))  # a_RL
            self.base_state = base.initial_state(self.n)
            self._pre_state = self.base_state.copy()  # memory before the coming period
            self.base_action = np.zeros((self.n, 4))
            self._res = np.zeros((self.n, 4))
            self._filt = np.zeros((self.n, 4))  # the low-passed residual (residual_filter)
            self._bind_views()

    def _bind_views(self) -> None:
        """The views into the batch's buffers (without a base the agent's obs, reward and
        action are the batch's own: nothing copied per step)."""
        b = self.batch
        if self.base is None:
            self.obs = b.obs
            self.reward = b.reward
            self.action = b.action
        self._ended = b.flags[:, FL_TERM:FL_TRUNC + 1]

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for k in ("_ended",) + (("obs", "reward", "action") if self.base is None else ()):
            state.pop(k)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickled: the views into the batch are views again (not frozen copies)."""
        self.__dict__.update(state)
        self._bind_views()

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
            self._filt[idx] = 0.0
            state = self.base.initial_state(len(idx))
            self._pre_state[idx] = state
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
        beta, filt = self._beta, self._filt
        if beta < 1.0:
            filt += beta * (res - filt)
            res = filt
        accel = self.injection == "acceleration"
        if accel:
            pred = base.predict
            ub, state = pred(b.obs, self._pre_state, accel_offset=res)  # type: ignore[call-arg]
        for j in range(k):
            if j and beta < 1.0:
                filt += beta * (self._res - filt)
            if accel:
                if j:
                    ub, state = pred(b.obs, state, accel_offset=res)  # type: ignore[call-arg]
                b.action[:] = ub
            else:
                if j:
                    ub, state = base.predict(b.obs, state)
                np.add(ub, res, out=b.action)
            b.step(None, 1, j > 0)
            rew += b.reward
            if j + 1 < k and ended.any(axis=1).all():
                break
        self._pre_state = state
        self.base_action, self.base_state = base.predict(b.obs, state)
        self.obs[:, :O.OBS_DIM] = b.obs
        self.obs[:, O.OBS_DIM:] = self.base_action


class BaseAlone:
    """The base controller alone on a residual environment: a_RL = 0, SB3's ``predict``.

        from stable_baselines3.common.evaluation import evaluate_policy
        env = gym.make("SchonfliesFTC-Residual-ANFITSM-v0")
        evaluate_policy(BaseAlone(), env)        # the base
        evaluate_policy(model, env)              # base + agent, same env

    With a zero residual the episode is the base controller's own, bit for bit (either
    injection point).  Stateless; ``state`` is passed through.
    """

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Zeros of the action's shape: (4,) for one observation, (N, 4) for a batch."""
        obs = np.asarray(observation)
        shape = (4,) if obs.ndim == 1 else (obs.shape[0], 4)
        return np.zeros(shape, dtype=np.float32), state

    def __repr__(self) -> str:
        return "BaseAlone()"


__all__ = ["BASE_FACTORY_GROUP", "DEFAULT_AGENT_PERIOD", "INJECTIONS", "MAX_RESIDUAL_FILTER",
           "AccelerationBase", "AgentBatch", "BaseAlone", "BasePolicy",
           "check_base_gains", "default_injection", "resolve_base", "set_base_factory"]
