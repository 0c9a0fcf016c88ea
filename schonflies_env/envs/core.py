"""The object both environments hold: episodes, residual core, spaces, scenarios, info.

:class:`EnvCore` owns everything the single environment (N = 1) and the native vector
environment (N sub-environments) share: it takes their configuration (one
:class:`~schonflies_env.envs.config.EnvConfig`, validated there), builds
the :class:`~schonflies_env.task.episode.EpisodeBatch` and the residual
:class:`~schonflies_env.envs.residual.AgentBatch`, the spaces, keeps each
sub-environment's scenario spec, resolves and draws scenarios (through the one
:func:`~schonflies_env.sim.scenario.resolve_scenario`), parses reset options, validates
actions and builds the step info with named columns.  A reset is two phases: :meth:`draw`
validates everything and changes nothing; :meth:`commit` applies it.

Copies (pickle, cloudpickle, deepcopy) behave like the original: the views the residual
core keeps into the batch are rebuilt on unpickling, and the reference table (derived from
nominal, trajectory and sample time) is rebuilt rather than pickled.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from schonflies_env.envs.config import (  # (scenario specs: checked by EnvConfig too)
    MAX_ERROR_BOUND,
    EnvConfig,
    check_scenario_spec,
    check_scenario_specs,
    config_signature,
    draw_scenario,
)
from schonflies_env.envs.residual import AgentBatch, BasePolicy, resolve_base
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.faults import fault_table
from schonflies_env.sim.scenario import Scenario, ScenarioSpec
from schonflies_env.task import observation as O
from schonflies_env.task.episode import (
    FL_ACTIVE,
    FL_TERM,
    FL_TRUNC,
    OUT_FAULT,
    OUT_IASE,
    OUT_ITAE,
    OUT_ITASE,
    OUT_TASK,
    OUT_TORQUE,
    EpisodeBatch,
)
from schonflies_env.task.trajectory import TrajectoryConfig

RESET_OPTIONS = ("scenario",)
RESET_INFO_KEYS = ("scenario", "faults", "fidelity")
PER_ENV_ATTRS = ("scenario", "scenario_spec", "np_random", "np_random_seed")
"""Attributes with one value per sub-environment (get_attr of the vector envs)."""


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


ACTIVE_FLAGS = tuple(_read_only(np.array([(m >> i) & 1 for i in range(4)], dtype=np.bool_))
                     for m in range(16))
"""The (4,) fault_active flags of each FLAGS[:, FL_ACTIVE] bit mask (what a single env's info
copies: a third of the cost of building them from the mask or from floats)."""
PHYSICS_INFO_KEYS = ("torque", "fault_torque", "fault_active", "task_error")
END_INFO_KEYS = ("ITAE", "ITASE", "IASE", "lost")
STEP_INFO_KEYS = PHYSICS_INFO_KEYS + END_INFO_KEYS
"""Every step's info: the physics of the last period and the criteria so far (so whatever
truncates an episode, a ``TimeLimit`` included, its last info holds ITAE, ITASE, IASE, lost)."""
MAX_ENVS = 1_000_000
"""chosen: more sub-environments than this is a slip (each holds a 130 kB noise block)."""


def check_render_mode(render_mode: object, metadata: dict) -> None:
    """None or one of ``metadata["render_modes"]``; "human" is refused with the ways there
    are to watch an episode."""
    if render_mode == "human":
        raise ValueError("render_mode='human': the environment opens no window; use "
                         "render_mode='rgb_array' (through gym.make, Gymnasium's "
                         "HumanRendering wrapper shows those frames if pygame is installed) or "
                         "write a video: schonflies_env.envs.animate.record_episode / "
                         "python -m baselines.animate")
    if render_mode is not None and (not isinstance(render_mode, str)
                                    or render_mode not in metadata["render_modes"]):
        raise ValueError(f"render_mode must be None or one of {metadata['render_modes']}, "
                         f"got {render_mode!r}")


def reset_info(sc: Scenario) -> dict[str, Any]:
    """What a reset tells about its drawn scenario: its (per-draw stable) name, its
    faults as plain data (actuators a1..a4 as 1..4, each with only its kind's fields) and
    the plant's drive train (``Fidelity.to_dict``: its level's name and every parameter,
    so a drawn one is on record)."""
    return {"scenario": sc.name, "faults": [f.to_dict() for f in sc.faults],
            "fidelity": sc.fidelity.to_dict()}


def spec_list(spec: object, n: int, check: bool = True) -> list[ScenarioSpec]:
    """N scenario specs from one spec or a list of N; each distinct one checked once
    (unless ``check`` is False: specs an :class:`EnvConfig` holds are checked already)."""
    if isinstance(spec, (list, tuple)):
        if len(spec) != n:
            raise ValueError(f"one scenario per sub-environment: got {len(spec)} for {n}")
        specs = list(spec)
    else:
        specs = [spec] * n
    if check:
        check_scenario_specs(specs)
    return specs  # type: ignore[return-value]


def check_plant_scenario(sc: Scenario, nominal: RobotParams) -> None:
    """What the plant will do with ``sc`` (its true robot, its fault rows), done now so a
    reset fails before anything changes."""
    sc.plant_params(nominal)
    fault_table(sc.faults)


def vector_seeds(seed: object, n: int) -> list[int | None]:
    """None, an int s (sub-environment i gets s + i) or a list of N ints/None."""
    if seed is None:
        return [None] * n
    if V.is_real_scalar(seed) or isinstance(seed, (bool, np.bool_, str)):
        s = V.env_seed(seed, "seed")
        assert s is not None
        return [s + i for i in range(n)]
    if not isinstance(seed, (list, tuple, np.ndarray)) or len(seed) != n:
        raise ValueError(f"seed must be None, a non-negative integer or a list of {n} seeds, "
                         f"got {seed!r:.80}")
    return [V.env_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]


def make_spaces(obs_dim: int, sim: SimConfig) -> tuple[spaces.Box, spaces.Box]:
    """(action space, observation space) of one environment."""
    act = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
    low = np.full(obs_dim, -np.inf)
    high = np.full(obs_dim, np.inf)
    low[O.TAU_PREV] = -sim.tau_max
    high[O.TAU_PREV] = sim.tau_max
    low[O.OBS_DIM:] = -1.0
    high[O.OBS_DIM:] = 1.0
    return act, spaces.Box(low, high, dtype=np.float64)


class EnvCore:
    """N episodes as the environments expose them (see the module docstring).

    Arguments: ``n`` episodes, their configuration (an :class:`EnvConfig` as ``config``, or
    its fields as keywords, which replace those of a ``config`` given with them: the
    arguments of :class:`~schonflies_env.envs.env.SchonfliesFTCEnv`) and ``parallel``
    (None/True/False).  Bad arguments raise ``ValueError`` (``ScenarioError``/
    ``ParameterError`` are ValueErrors) or ``TypeError`` for an object of the wrong type.
    """

    @config_signature
    def __init__(self, n: int, config: EnvConfig | None = None, parallel: bool | None = None,
                 **kwargs: Any) -> None:
        c = EnvConfig.from_kwargs(kwargs, config, "EnvCore.__init__", ("n", "parallel"))
        n = V.integer(n, "num_envs", lo=1, hi=MAX_ENVS, error=ValueError)
        parallel = V.optional_flag(parallel, "parallel", ValueError)
        self.config = c  # what was asked: a None field is resolved below (agent_period, ...)
        self._specs = spec_list(c.scenario, n, check=False)  # (EnvConfig checked them)
        rng0 = np.random.default_rng(0)
        first = [draw_scenario(s, rng0) for s in self._specs]
        self.batch = EpisodeBatch(first, c.nominal, c.sim, c.trajectory, c.error_bound,
                                  c.reward_scale, parallel=parallel,
                                  effort_weight=c.effort_weight, fidelity=c.fidelity)
        self.base: BasePolicy | None = resolve_base(c.base, self.batch.nominal, self.batch.sim,
                                                    c.base_gains)
        self.agents = AgentBatch(self.batch, self.base, c.agent_period, c.residual_scale,
                                 c.injection, c.residual_filter)
        self.action_space, self.observation_space = make_spaces(self.agents.obs_dim,
                                                                self.batch.sim)
        # an attribute, not a view of the config: step_single reads it every step
        self.max_episode_steps = c.max_episode_steps
        self.elapsed = np.zeros(n, dtype=np.int64)  # agent steps of each running episode
        self._fig: Any = None
        self._bind_rows()

    def _bind_rows(self) -> None:
        """Row 0's views that :meth:`step_single` reads and writes (taken once: a view costs
        ~60 ns a step; every buffer lives as long as the batch)."""
        ag, b = self.agents, self.batch
        self._row0 = (ag.action[0], b.out[0], b.flags[0], ag.obs[0], ag.reward)

    # Copies --------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_fig"] = None  # the renderer's matplotlib figure: made again on demand
        del state["_row0"]  # views: a pickled view would come back a frozen copy
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_rows()

    # What both environments expose ------------------------------------------------------
    @property
    def n(self) -> int:
        return self.batch.n

    @property
    def sim(self) -> SimConfig:
        return self.batch.sim

    @property
    def nominal(self) -> RobotParams:
        return self.batch.nominal

    @property
    def trajectory(self) -> TrajectoryConfig:
        return self.batch.trajectory

    @property
    def agent_period(self) -> int:
        return self.agents.agent_period

    @property
    def residual_scale(self) -> float:
        return self.agents.residual_scale

    @property
    def injection(self) -> str:
        """Where the residual enters: "torque" or "acceleration" (residual.py)."""
        return self.agents.injection

    @property
    def dt(self) -> float:
        """Simulated time of one step [s] (k L)."""
        return self.agent_period * self.sim.sample_time

    @property
    def obs(self) -> np.ndarray:
        """(N, obs_dim) agent observations (a live buffer: copy what you keep)."""
        return self.agents.obs

    @property
    def reward(self) -> np.ndarray:
        """(N,) rewards of the last step (a live buffer)."""
        return self.agents.reward

    @property
    def terminated(self) -> np.ndarray:
        return self.batch.terminated

    @property
    def truncated(self) -> np.ndarray:
        """(N,) the reference ended, or ``max_episode_steps`` agent steps were taken."""
        if self.max_episode_steps is None:
            return self.batch.truncated
        return self.batch.truncated | ((self.elapsed >= self.max_episode_steps)
                                       & ~self.batch.terminated)

    @property
    def reference_steps(self) -> int:
        """Agent steps from a reset to the reference's end (the episode's full length)."""
        return -(-self.batch.k_end // self.agent_period)

    @property
    def episode_steps(self) -> int:
        """Agent steps of an episode that is not lost: the reference's end or
        ``max_episode_steps``, whichever comes first."""
        m = self.max_episode_steps
        return self.reference_steps if m is None else min(m, self.reference_steps)

    @property
    def scenarios(self) -> list[Scenario]:
        """The scenario of every episode now running."""
        return list(self.batch.scenarios)

    @property
    def scenario_specs(self) -> tuple[ScenarioSpec, ...]:
        """What each episode's next reset draws from."""
        return tuple(self._specs)

    def set_scenario_spec(self, index: Sequence[int], spec: ScenarioSpec) -> None:
        """Let episodes ``index`` draw from ``spec`` from their next reset on (checked now)."""
        check_scenario_spec(spec)
        for i in index:
            self._specs[int(i)] = spec

    # Reset ---------------------------------------------------------------------------
    def parse_reset_options(self, options: object, vector: bool) -> dict[str, Any]:
        """Validated reset options: ``scenario`` as N specs (each checked), and for the
        vector env ``reset_mask`` as the indices to reset (else None)."""
        if options is None:
            options = {}
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict, got {type(options).__name__}")
        known = RESET_OPTIONS + (("reset_mask",) if vector else ())
        unknown = [k for k in options if k not in known]
        if unknown:
            raise ValueError(f"unknown reset options {sorted(map(str, unknown))}; "
                             f"known: {list(known)}")
        out: dict[str, Any] = {"reset_mask": None}
        if "scenario" in options:
            spec = options["scenario"]
            if not vector and isinstance(spec, (list, tuple)):
                raise ScenarioError("options['scenario'] of the single env is one spec")
            out["scenario"] = spec_list(spec, self.n)
        mask = options.get("reset_mask")
        if mask is not None:
            m = np.asarray(mask)
            if m.shape != (self.n,) or m.dtype != np.bool_ or not m.any():
                raise ValueError(f"options['reset_mask'] must be a ({self.n},) bool array "
                                 f"with at least one True, got {mask!r}")
            out["reset_mask"] = np.flatnonzero(m)
        return out

    def draw(self, specs: Sequence[ScenarioSpec],
             rngs: Sequence[np.random.Generator]) -> tuple[list[Scenario], list[int]]:
        """The scenarios of the coming episodes and the seeds of their noise streams, drawn
        from ``rngs`` (the scenario's own seed if it has one), checked as the plant will
        use them.  Changes nothing but the generators."""
        scenarios, seeds = [], []
        for spec, rng in zip(specs, rngs, strict=True):
            sc = draw_scenario(spec, rng)
            check_plant_scenario(sc, self.nominal)
            sc = self.batch.prepare_scenarios([sc])[0]  # the batch's fidelity, checked
            scenarios.append(sc)
            seeds.append(sc.seed if sc.seed is not None else int(rng.integers(2**63)))
        return scenarios, seeds

    def commit(self, index: np.ndarray | None, scenarios: list[Scenario], seeds: list[int],
               specs: Sequence[ScenarioSpec] | None = None) -> np.ndarray:
        """Start the drawn episodes (all, or rows ``index``); ``specs`` (one per row)
        become their specs for later resets.  Returns their observations."""
        if specs is not None:
            rows = range(self.n) if index is None else index
            for i, s in zip(rows, specs, strict=True):
                self._specs[int(i)] = s
        obs = self.agents.reset(index, scenarios, seeds)
        self.elapsed[slice(None) if index is None else index] = 0
        return obs

    # Step ------------------------------------------------------------------------------
    def step(self, action: object, single: bool = False) -> None:
        """One agent step; ``action`` (4,) for the single env (``single``) or (N, 4): real
        finite numbers (ValueError otherwise; nothing changes)."""
        if single:
            self.agents.action[0] = V.action(action, None)
            self.agents.step()
        else:
            self.agents.step(V.action(action, self.n))
        self.elapsed += 1

    def step_single(self, action: object) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step of the single env (N = 1): (obs, reward, terminated, truncated, info).

        The lean path of ``env.step``: a float ndarray of shape (4,) goes straight into the
        action buffer (the compiled step, or the residual core, refuses a non-finite one
        before anything moves); anything else goes through the validation layer.  The info
        is built from one copy of the batch's output row.
        """
        act0, out0, flags0, obs0, reward = self._row0
        if type(action) is np.ndarray and action.shape == (4,) and action.dtype.kind == "f":
            act0[...] = action  # (`[...]`: 70 ns less than `[:]`)
        else:
            act0[...] = V.action(action, None)
        self.agents.step()
        row = out0.copy()
        fl = flags0.tolist()
        terminated = fl[FL_TERM] != 0
        truncated = fl[FL_TRUNC] != 0
        limit = self.max_episode_steps
        if limit is not None:  # (the count is read only against a limit)
            elapsed = self.elapsed
            elapsed[0] += 1  # a scalar update: `elapsed += 1` on the (1,) array costs 0.7 µs
            truncated = truncated or (not terminated and elapsed[0] >= limit)
        info = {"torque": row[OUT_TORQUE], "fault_torque": row[OUT_FAULT],
                "fault_active": ACTIVE_FLAGS[fl[FL_ACTIVE]].copy(), "task_error": row[OUT_TASK],
                "ITAE": row.item(OUT_ITAE), "ITASE": row.item(OUT_ITASE),
                "IASE": row.item(OUT_IASE), "lost": terminated}
        return obs0.copy(), reward.item(0), terminated, truncated, info

    def physics_info(self) -> dict[str, np.ndarray]:
        """The physics of every row's last period (copies): torque, fault_torque,
        fault_active, task_error."""
        b = self.batch
        return {"torque": b.torque.copy(), "fault_torque": b.fault_torque.copy(),
                "fault_active": b.fault_active, "task_error": b.task_error.copy()}

    def step_info(self) -> dict[str, np.ndarray]:
        """Every row's step info (:data:`STEP_INFO_KEYS`, copies): the physics and the
        criteria so far."""
        info = self.physics_info()
        c = self.batch.criteria
        info.update(ITAE=c[:, 0].copy(), ITASE=c[:, 1].copy(), IASE=c[:, 2].copy(),
                    lost=self.batch.terminated.copy())
        return info

    # Rendering -------------------------------------------------------------------------
    def render(self, i: int, alarm: np.ndarray | None = None,
               alarm_since: np.ndarray | None = None) -> np.ndarray:
        """A (480, 640, 3) uint8 frame of episode ``i`` (see render.FrameRenderer); ``alarm``:
        the FDI's (4,) flags now, if any; ``alarm_since``: each actuator's first alarm time."""
        from schonflies_env.envs.render import FrameRenderer

        b = self.batch
        if self._fig is None:
            self._fig = FrameRenderer(self.nominal, b.reference["X"],
                                      b.k_end * self.sim.sample_time, b.error_bound)
        k = min(int(b.k[i]), b.k_end)
        obs = b.obs[i]
        return self._fig.frame(b.plant.state[i, :4], k, k * self.sim.sample_time,
                               b.scenarios[i], b.fault_active[i],
                               obs[O.THETA] - obs[O.THETA_D], alarm, alarm_since)

    def close(self) -> None:
        self._fig = None


class CoreViews:
    """What both environments expose of their :class:`EnvCore` (``self.core``)."""

    core: EnvCore

    @property
    def config(self) -> EnvConfig:
        """The configuration the environment was built from (:class:`EnvConfig`; later
        scenario changes are in ``scenario_specs``): ``SchonfliesFTCEnv(env.config)``, or
        ``SchonfliesFTCVectorEnv(env.num_envs, env.config)``, builds the same one again."""
        return self.core.config

    @property
    def batch(self) -> EpisodeBatch:
        """The episode batch behind the environment (N = 1 for the single env)."""
        return self.core.batch

    @property
    def sim(self) -> SimConfig:
        return self.core.sim

    @property
    def nominal(self) -> RobotParams:
        return self.core.nominal

    @property
    def trajectory(self) -> TrajectoryConfig:
        return self.core.trajectory

    @property
    def base(self) -> BasePolicy | None:
        return self.core.base

    @property
    def agent_period(self) -> int:
        return self.core.agent_period

    @property
    def residual_scale(self) -> float:
        return self.core.residual_scale

    @property
    def injection(self) -> str:
        """Where the residual enters: "torque" or "acceleration" (residual.py)."""
        return self.core.injection

    @property
    def dt(self) -> float:
        """Simulated time of one step [s] (k L)."""
        return self.core.dt


__all__ = ["END_INFO_KEYS", "CoreViews", "MAX_ERROR_BOUND", "PER_ENV_ATTRS", "PHYSICS_INFO_KEYS",
           "RESET_INFO_KEYS", "RESET_OPTIONS", "STEP_INFO_KEYS", "EnvConfig", "EnvCore",
           "check_render_mode", "check_scenario_spec", "check_scenario_specs", "draw_scenario",
           "reset_info", "make_spaces", "spec_list", "vector_seeds"]
