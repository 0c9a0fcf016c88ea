"""One environment configuration: the constructor parameters the environments share.

:class:`~schonflies_env.envs.core.EnvCore`, the single environment
:class:`~schonflies_env.envs.env.SchonfliesFTCEnv` and the native vector environment
:class:`~schonflies_env.envs.vector_env.SchonfliesFTCVectorEnv` take the same parameters;
they are the fields of :class:`EnvConfig` (their names, defaults and meanings are those of
SchonfliesFTCEnv's docstring, "Arguments", and docs/environment.md), so the list and its
defaults exist once.  Each class takes them as ``config=EnvConfig(...)`` or as keyword
arguments (:meth:`EnvConfig.from_kwargs`); what only some of them take stays theirs:
``render_mode`` (the two environments), ``num_envs``/``n`` and ``parallel`` (the batched ones).
What a scenario spec means (:func:`draw_scenario`, :func:`check_scenario_spec`) lives here
too, so that the config checks its ``scenario`` the way a reset draws it (``core`` re-exports
them under the same names).

```python
from schonflies_env.envs.config import EnvConfig
cfg = EnvConfig(scenario="random", base="ctc")
env = gym.make("SchonfliesFTC-v0", config=cfg)
twin = SchonfliesFTCEnv(env.unwrapped.config)       # the same environment again
also = SchonfliesFTCEnv(**cfg.as_kwargs())          # the same
```
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from schonflies_env.envs.residual import BasePolicy, BaseSpec, check_base_gains
from schonflies_env.robot import validation as V
from schonflies_env.robot.params import ERROR_BOUND, RobotParams, SimConfig
from schonflies_env.sim.families import ScenarioFamily, ScenarioPool, content_hash
from schonflies_env.sim.fidelity import FidelitySpec
from schonflies_env.sim.scenario import Scenario, ScenarioSpec, resolve_scenario
from schonflies_env.task.episode import MAX_EFFORT_WEIGHT, MAX_REWARD_SCALE
from schonflies_env.task.trajectory import TrajectoryConfig

MAX_ERROR_BOUND = np.pi
"""chosen: a joint error bound beyond pi rad is no bound."""


def draw_scenario(spec: object, rng: np.random.Generator) -> Scenario:
    """The scenario of one episode from its spec: a family (``{"family": name, ...}`` in
    :class:`~schonflies_env.sim.families.ScenarioFamily`'s schema, or a ScenarioFamily)
    draws from ``rng`` and names the draw ``<family>-<content hash>``; a
    :class:`~schonflies_env.sim.families.ScenarioPool` draws one of its fixed scenarios
    (unrenamed); ``"random"`` draws
    :func:`~schonflies_env.sim.scenario.random_scenario` and names it ``random-<hash>``;
    anything else is :func:`~schonflies_env.sim.scenario.resolve_scenario`'s."""
    if isinstance(spec, dict) and "family" in spec:
        return ScenarioFamily.from_dict(spec).draw(rng)
    if isinstance(spec, (ScenarioFamily, ScenarioPool)):
        return spec.draw(rng)
    sc = resolve_scenario(spec, rng)  # type: ignore[arg-type]
    if isinstance(spec, str) and spec == "random":
        sc = dataclasses.replace(sc, name=f"random-{content_hash(sc)}")
    return sc


def check_scenario_spec(spec: object) -> Scenario:
    """Resolve ``spec`` with a fixed generator: a bad name, file, dict or family fails now."""
    return draw_scenario(spec, np.random.default_rng(0))


def check_scenario_specs(specs: Sequence[object]) -> None:
    """:func:`check_scenario_spec` on each distinct spec of ``specs`` once."""
    checked: set[int] = set()
    for s in specs:
        if id(s) not in checked:
            check_scenario_spec(s)
            checked.add(id(s))


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Every constructor parameter the environments share, validated once on construction.

    A bad value raises what the environments' constructors raised for it: ``ValueError``
    (``ScenarioError`` is one) or ``TypeError`` for an object of the wrong type.  Checked
    here: ``scenario`` (each spec resolved once, as at ``make``), ``error_bound``,
    ``reward_scale``, ``effort_weight``, ``max_episode_steps``, ``nominal``, ``sim``,
    ``trajectory``, ``base`` (its type) and ``base_gains``; numbers are stored as the plain
    ``float``/``int`` the environment uses.  ``agent_period``, ``residual_scale``,
    ``injection`` and ``residual_filter`` are checked by the residual core
    (:class:`~schonflies_env.envs.residual.AgentBatch`) and ``fidelity`` by
    :class:`~schonflies_env.task.episode.EpisodeBatch` when the environment is built: their
    valid values and defaults depend on the resolved base controller and drive train.
    A field left at None keeps that default: the resolved value is the environment's
    (``env.agent_period``, ``env.residual_scale``, ``env.injection``), the config keeps what
    was asked for, so it builds the same environment again.
    """

    scenario: ScenarioSpec | Sequence[ScenarioSpec] = "paper"
    """"paper" (default), "paper_nofault", "paper_noisy", "nominal", "random", a JSON file, a
    dict, a `Scenario`, or a scenario family `{"family": name, ...}`
    (`schonflies_env.sim.families.ScenarioFamily`'s schema: kinds, n_faults, magnitude,
    onset, rate, noise_theta, ...; drawn from `np_random` at every reset);
    `reset(options={"scenario": ...})` changes it for this episode and the following ones.  A
    bad one raises `ScenarioError` at once.  The vector env: ``scenario`` may be a list of N
    specs (the single env refuses a list)."""
    error_bound: float = ERROR_BOUND
    """(0.2 rad) Termination: the robot is lost: |e|_∞ > error_bound (``params.ERROR_BOUND``)."""
    reward_scale: float = 1.0
    """(1.0) r_k = -reward_scale · t_k · |Θ(t_k) - Θ_d(t_k)|₁ · L per control period."""
    nominal: RobotParams | None = None
    """(`RobotParams`, the controllers' and the reference's model)."""
    sim: SimConfig | None = None
    """(`SimConfig`)."""
    trajectory: TrajectoryConfig | None = None
    """(`TrajectoryConfig`)."""
    base: BaseSpec = "none"
    """"none" (default), "anfitsm", "hsia", "jin", "smc", "ctc" or a
    `controllers.base.Controller`."""
    agent_period: int | None = None
    """k (default 1 without a base, 10 = 2 ms with one)."""
    residual_scale: float | None = None
    """α (default 0.3 on SMC/CTC, 0.001 on the time-delay bases, only with a base)."""
    effort_weight: float = 0.0
    """(0.0) Optional effort term (off by default): -reward_scale · effort_weight · |a|₂² · L."""
    max_episode_steps: int | None = None
    """The envs take `max_episode_steps` too (the native vector env gets the id's from
    `gym.make_vec`): an episode is then truncated after min(N, the reference's length) steps
    (docs/environment.md)."""
    injection: str | None = None
    """where the residual enters, "torque" (added to the base's command) or "acceleration"
    (added to Eq. 35's v inside a time-delay base's law, α in rad/s²); default per base
    (docs/rl.md)."""
    fidelity: FidelitySpec = None
    """the plant's drive train, "ideal" (default: the rigid plant), "industrial", "worn" or a
    dict of the effects' parameters (docs/fidelity.md); the controllers' model stays rigid.
    None keeps each scenario's own (`Scenario.fidelity`)."""
    residual_filter: float | None = None
    """T_f [s] of a first-order low pass on the residual, per control period (0, the default:
    none; schonflies_env.envs.residual)."""
    base_gains: Mapping[str, float] | None = None
    """gains of the named base over the project's (e.g. those a trained agent's run pins)."""

    def __post_init__(self) -> None:
        # The checks EnvCore made before building anything, in its order (so a bad value
        # fails with the message it always had); the dataclass is frozen: set through object.
        set_ = object.__setattr__
        if self.max_episode_steps is not None:
            set_(self, "max_episode_steps", V.integer(self.max_episode_steps,
                                                      "max_episode_steps", lo=1,
                                                      error=ValueError))
        set_(self, "error_bound", V.real(self.error_bound, "error_bound", lo=0.0, lo_open=True,
                                         hi=MAX_ERROR_BOUND, error=ValueError))
        set_(self, "reward_scale", V.real(self.reward_scale, "reward_scale", lo=0.0,
                                          lo_open=True, hi=MAX_REWARD_SCALE, error=ValueError))
        set_(self, "effort_weight", V.real(self.effort_weight, "effort_weight", lo=0.0,
                                           hi=MAX_EFFORT_WEIGHT, error=ValueError))
        V.instance(self.nominal, RobotParams, "nominal", optional=True)
        V.instance(self.sim, SimConfig, "sim", optional=True)
        V.instance(self.trajectory, TrajectoryConfig, "trajectory", optional=True)
        if not (self.base is None or isinstance(self.base, (str, BasePolicy))):
            raise TypeError(f"base must be a controller name, 'none' or a controller with "
                            f"predict, initial_state and default_residual_scale, got "
                            f"{type(self.base).__name__}")
        spec = self.scenario
        check_scenario_specs(list(spec) if isinstance(spec, (list, tuple)) else [spec])
        check_base_gains(self.base_gains, self.base)

    # Building one --------------------------------------------------------------------
    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The fields, in order: the keywords every environment takes."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any], config: EnvConfig | None = None,
                    owner: str = "EnvConfig", own: Sequence[str] = ()) -> EnvConfig:
        """The configuration of ``owner(config, **kwargs)``: ``config`` (None: every field's
        default) with ``kwargs`` replacing its fields, validated once.

        :param owner: the callable named in an error (e.g. ``"SchonfliesFTCEnv.__init__"``).
        :param own: the owner's own keywords, listed with the fields in the error.
        :raises TypeError: naming a keyword that is no field (as Python's own for a misspelt
            argument, with the closest field and the known ones), or a ``config`` that is
            not an :class:`EnvConfig`.
        """
        names = cls.field_names()
        for key in kwargs:
            if key not in names:
                close = difflib.get_close_matches(str(key), names + tuple(own), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise TypeError(f"{owner}() got an unexpected keyword argument {key!r}{hint}; "
                                f"it takes the EnvConfig fields {list(names)}"
                                + (f" and {list(own)}" if own else ""))
        if config is None:
            return cls(**kwargs)
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig or None, got "
                            f"{type(config).__name__}")
        return dataclasses.replace(config, **kwargs) if kwargs else config

    def as_kwargs(self) -> dict[str, Any]:
        """The fields as keyword arguments (shallow: the objects themselves, not copies).
        Through ``gym.make`` pass ``config=`` instead: there ``max_episode_steps=`` is
        gym.make's own (its ``TimeLimit``'s) and never reaches the environment."""
        return {name: getattr(self, name) for name in self.field_names()}


F = TypeVar("F", bound=Callable[..., None])


def config_signature(init: F) -> F:
    """Decorator of an ``__init__(..., **kwargs)`` that forwards ``kwargs`` to
    :meth:`EnvConfig.from_kwargs`: ``inspect.signature``/``help`` show the fields as
    keyword-only parameters with their defaults (read from EnvConfig, not typed again)."""
    sig = inspect.signature(init)
    params = [p for p in sig.parameters.values() if p.kind != p.VAR_KEYWORD]
    head = [p for p in params if p.kind != p.KEYWORD_ONLY]
    tail = [p for p in params if p.kind == p.KEYWORD_ONLY]
    fields = [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                                annotation=f.type) for f in dataclasses.fields(EnvConfig)]
    init.__signature__ = sig.replace(parameters=head + fields + tail)  # type: ignore[attr-defined]
    return init


__all__ = ["MAX_ERROR_BOUND", "EnvConfig", "check_scenario_spec", "check_scenario_specs",
           "config_signature", "draw_scenario"]
