"""SchonfliesFTC-v0: tracking a pick-and-place reference with a faulty Schönflies robot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from schonflies_env.envs.residual import AgentBatch, BaseSpec, resolve_base
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import ERROR_BOUND, RobotParams, SimConfig
from schonflies_env.sim.scenario import Scenario, random_scenario, resolve_scenario
from schonflies_env.task import observation as O
from schonflies_env.task.episode import OUT_INFO, EpisodeBatch
from schonflies_env.task.trajectory import TrajectoryConfig

ScenarioSpec = str | Path | dict | Scenario

RESET_OPTIONS = ("scenario",)


def make_scenario(spec: ScenarioSpec, rng: np.random.Generator) -> Scenario:
    """A scenario from a name ("paper", "paper_nofault", "nominal", "random"), a JSON
    file, a dict or a Scenario; "random" draws from ``rng``.

    :raises ScenarioError: unknown name, missing or malformed file or dict.
    """
    if isinstance(spec, str) and spec == "random":
        return random_scenario(rng)
    if not isinstance(spec, (str, Path, dict, Scenario)):
        raise ScenarioError(f"a scenario is a name, a JSON file path, a dict or a Scenario, "
                            f"got {type(spec).__name__}")
    return resolve_scenario(spec)


def check_scenario_spec(spec: ScenarioSpec) -> None:
    """Fail now (at ``make`` or ``reset``) on a bad scenario, not at the first step."""
    make_scenario(spec, np.random.default_rng(0))


def draw_episode(spec: ScenarioSpec, rng: np.random.Generator) -> tuple[Scenario, int]:
    """The scenario of one episode and the seed of its noise stream, both from ``rng``
    (the environment's ``np_random``): the scenario's own seed if it has one."""
    sc = make_scenario(spec, rng)
    return sc, (sc.seed if sc.seed is not None else int(rng.integers(2**63)))


def parse_reset_options(options: dict[str, Any] | None) -> dict[str, Any]:
    options = options or {}
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict, got {type(options).__name__}")
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)}; known: {list(RESET_OPTIONS)}")
    return options


def check_render_mode(render_mode: str | None, metadata: dict) -> None:
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise ValueError(f"render_mode must be None or one of {metadata['render_modes']}, "
                         f"got {render_mode!r}")


def attach_core(env: Any, scenarios: list[Scenario], nominal: RobotParams | None,
                sim: SimConfig | None, trajectory: TrajectoryConfig | None, error_bound: float,
                reward_scale: float, parallel: bool | None, effort_weight: float,
                base: BaseSpec, agent_period: int | None,
                residual_scale: float | None) -> AgentBatch:
    """Build the episodes and the residual core that a single or vector env steps, and give
    ``env`` the attributes both expose (sim, nominal, trajectory, base, agent_period,
    residual_scale, ``_batch``, ``_core``)."""
    batch = EpisodeBatch(scenarios, nominal, sim, trajectory, error_bound, reward_scale,
                         parallel=parallel, effort_weight=effort_weight)
    env.sim, env.nominal, env.trajectory = batch.sim, batch.nominal, batch.trajectory
    env.base = resolve_base(base, batch.nominal, batch.sim)
    core = AgentBatch(batch, env.base, agent_period, residual_scale)
    env._core, env._batch = core, batch
    env.agent_period, env.residual_scale = core.agent_period, core.residual_scale
    return core


def make_spaces(core: AgentBatch, sim: SimConfig) -> tuple[spaces.Box, spaces.Box]:
    """(action space, observation space) of one environment."""
    act = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
    low = np.full(core.obs_dim, -np.inf)
    high = np.full(core.obs_dim, np.inf)
    low[O.TAU_PREV] = -sim.tau_max
    high[O.TAU_PREV] = sim.tau_max
    low[O.OBS_DIM:] = -1.0
    high[O.OBS_DIM:] = 1.0
    return act, spaces.Box(low, high, dtype=np.float64)


class SchonfliesFTCEnv(gym.Env):
    """
    ## Description

    A 4-DOF Schönflies parallel manipulator (a modified Veloce with four R-(SS)² arms,
    Ghaf-Ghanbari, Mazare and Taghizadeh, Robotica 39, 2021) must track a quintic
    B-spline pick-and-place reference (Section 5 of the paper) while its actuators fail
    (Eq. 44 in the default scenario, at T_f = 1.5 s).  The plant is the closed-chain
    Lagrangian model of Section 4 (with the sign of G fixed), integrated with RK4 under
    a zero-order hold at the control sample time L = 0.2 ms; commands saturate at
    ±τ_max = 30 N m.  By default one step is one control period and the policy is the
    controller; in residual mode (`base=...`) a base controller runs at L and the agent
    adds a correction every `agent_period` periods (see *Residual mode*).

    ## Action Space

    `Box(-1, 1, (4,), float32)`.  Values outside [-1, 1] are clipped (the actuator
    saturates); a wrong shape, NaN or inf raises `ValueError` and changes nothing.

    | Num | Action (`base="none"`)            | Action (residual mode)          | Min | Max |
    |-----|-----------------------------------|---------------------------------|-----|-----|
    | 0-3 | torque of actuator i / τ_max      | residual a_RL,i (τ += α τ_max a) | -1  | 1   |

    ## Observation Space

    `Box(-inf, inf, (25,), float64)` (bounded where physics bounds it), only what a real
    controller has — nothing privileged (no true parameter, no fault):

    | Num   | Observation                                      | Unit     |
    |-------|--------------------------------------------------|----------|
    | 0-3   | measured joint angles Θ (scenario noise)         | rad      |
    | 4-7   | measured joint rates Θ̇ (scenario noise)          | rad/s    |
    | 8-11  | reference Θ_d                                    | rad      |
    | 12-15 | reference Θ̇_d                                    | rad/s    |
    | 16-19 | reference Θ̈_d                                    | rad/s²   |
    | 20    | time t                                           | s        |
    | 21-24 | previous saturated command τ_{t-L}               | N m      |
    | 25-28 | residual mode only: the base's coming action      | τ/τ_max  |

    ## Rewards

    r_k = -reward_scale · t_k · |Θ(t_k) - Θ_d(t_k)|₁ · L per control period (true joint
    error), the period's share of ITAE = ∫ t |e|₁ dt (Eq. 45) on the sample grid; an agent
    step sums its periods.  The undiscounted return is therefore -reward_scale · ITAE.
    Optional effort term (off by default): -reward_scale · effort_weight · |a|₂² · L.
    If the robot is lost, the last reward also charges every remaining period at the
    error bound (|e|₁ = 4 · error_bound, |a|₂² = 4), so terminating early never pays:
    the return of a lost episode is below that of one that stays at the bound to the end.

    ## Starting State

    At rest on the reference's start pose (Θ = Θ_d(0) up to sensor noise, Θ̇ = 0),
    τ_prev = 0.  The scenario (and with it the plant's uncertainty, faults and noise) is
    drawn at every reset from `np_random` ("random") or fixed (every other scenario).

    ## Episode End

    * Truncation: the end of the reference (3.5 s, 17,500 control periods at L = 0.2 ms
      with the default `TrajectoryConfig`).  No `TimeLimit` wrapper is needed.
    * Termination: the robot is lost: |e|_∞ > error_bound, or the pose became
      unreachable or singular.

    ## Info

    Every step (of the last control period): `torque` (4,) saturated command [N m],
    `fault_torque` (4,) ground truth Φ = commanded − delivered [N m], `fault_active` (4,)
    bool, the fault of actuator i has begun, `task_error` (4,) 𝒳 − 𝒳_d [m, m, m, rad].
    At the episode's end also `ITAE`, `ITASE`, `IASE` (Eq. 45, joint space, without the
    termination charge) and `lost`.  `reset` returns `{"scenario": name}`.

    ## Arguments

    ```python
    import gymnasium as gym
    import schonflies_env  # registers the environment
    env = gym.make("SchonfliesFTC-v0")                       # paper scenario
    env = gym.make("schonflies_env:SchonfliesFTC-v0")        # same, imports the package
    env = gym.make("SchonfliesFTC-v0", scenario="nominal")   # no fault, exact model
    env = gym.make("SchonfliesFTC-v0", scenario="random")    # taxonomy faults, noise
    env = gym.make("SchonfliesFTC-v0", scenario="my_scenario.json")
    env = gym.make("SchonfliesFTC-v0", base="anfitsm")       # residual RL on ANFITSM-TDE
    env = gym.make("SchonfliesFTC-v0", base="ctc", agent_period=5, residual_scale=0.2)
    envs = gym.make_vec("SchonfliesFTC-v0", num_envs=64)     # native vector env
    obs, info = env.reset(seed=0, options={"scenario": "paper_nofault"})
    ```

    * `scenario`: "paper" (default), "paper_nofault", "nominal", "random", a JSON file,
      a dict or a `Scenario`; `reset(options={"scenario": ...})` changes it for this
      episode and the following ones.  A bad one raises `ScenarioError` at once.
    * `base`: "none" (default), "anfitsm", "hsia", "jin", "smc", "ctc" or a
      `controllers.base.Controller`.  `agent_period` k (default 1 without a base, 10 =
      2 ms with one), `residual_scale` α (default 0.3 on SMC/CTC, 0.001 on the
      time-delay bases, only with a base).
    * `error_bound` (0.2 rad), `reward_scale` (1.0), `effort_weight` (0.0), `nominal`
      (`RobotParams`, the controllers' and the reference's model), `sim` (`SimConfig`),
      `trajectory` (`TrajectoryConfig`), `render_mode` (None or "rgb_array").

    ## Residual mode

    a_j = base(obs_j) + α · clip(a_RL, −1, 1) on every control period j; the base runs at
    L with its own memory, the agent's a_RL is held over k periods (one env step).  With
    a_RL = 0 the episode is exactly the base controller's.  See schonflies_env.envs.residual.

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: ScenarioSpec = "paper",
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
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        self.render_mode = render_mode
        check_scenario_spec(scenario)  # a bad name or file fails at make()
        self._scenario_spec = scenario
        first = make_scenario(scenario, np.random.default_rng(0))
        attach_core(self, [first], nominal, sim, trajectory, error_bound, reward_scale, False,
                    effort_weight, base, agent_period, residual_scale)
        self.action_space, self.observation_space = make_spaces(self._core, self.sim)
        self._act = self._core.action
        self._done = True
        self._fig = None

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        return self._batch.scenarios[0]

    @property
    def dt(self) -> float:
        """Simulated time of one step [s] (k L)."""
        return self.agent_period * self.sim.sample_time

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = parse_reset_options(options)
        if "scenario" in options:
            check_scenario_spec(options["scenario"])
            self._scenario_spec = options["scenario"]
        sc, noise_seed = draw_episode(self._scenario_spec, self.np_random)
        obs = self._core.reset(None, [sc], [noise_seed])[0]
        self._done = False
        return obs, {"scenario": sc.name}

    def step(self, action):
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset() first")
        if np.shape(action) != (4,):
            raise ValueError(f"action must have shape (4,), got {np.shape(action)}")
        core = self._core
        self._act[0] = action
        core.step()
        b = self._batch
        fl = b.flags[0]
        terminated = fl[1] != 0
        truncated = fl[2] != 0
        row = b.out[0, OUT_INFO].copy()
        info = {"torque": row[4:8], "fault_torque": row[8:12], "fault_active": row[12:16] != 0.0,
                "task_error": row[:4]}
        if terminated or truncated:
            self._done = True
            itae, itase, iase = b.criteria[0]
            info.update(ITAE=float(itae), ITASE=float(itase), IASE=float(iase),
                        lost=bool(terminated))
        return core.obs[0].copy(), float(core.reward[0]), bool(terminated), bool(truncated), info

    def render(self):
        """rgb_array: the robot at its true pose, the reference path and the reference's
        current point (matplotlib, offscreen Agg canvas), an (H, W, 3) uint8 array."""
        if self.render_mode != "rgb_array":
            return None
        return render_frame(self, 0)

    def close(self) -> None:
        self._fig = None


def render_frame(env: Any, i: int) -> np.ndarray:
    """Draw episode i of ``env`` (its ``_batch``, ``nominal``; figure cached in ``_fig``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from schonflies_env.envs.render import draw_robot

    b = env._batch
    if getattr(env, "_fig", None) is None:
        fig = Figure(figsize=(4.8, 4.8), dpi=100)
        FigureCanvasAgg(fig)
        env._fig = fig
    fig = env._fig
    fig.clear()
    ax = fig.add_subplot(projection="3d")
    X_ref = b.reference["X"]
    k = min(int(b.k[i]), b.k_end)
    draw_robot(ax, env.nominal, b.plant.state[i, :4], reference_path=X_ref, labels=False)
    ax.scatter(X_ref[k, 0], X_ref[k, 1], -X_ref[k, 2], color="purple", s=30, marker="x")
    ax.view_init(elev=18, azim=-60)
    ax.set_title(f"t = {k * env.sim.sample_time:.3f} s   scenario: {b.scenarios[i].name}",
                 fontsize=9)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


__all__ = ["SchonfliesFTCEnv", "draw_episode", "make_scenario"]
