"""SchonfliesFTC-v0: tracking a pick-and-place reference with a faulty Schönflies robot."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.utils import seeding

from schonflies_env.envs.config import EnvConfig, config_signature
from schonflies_env.envs.core import CoreViews, EnvCore, check_render_mode, reset_info
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.scenario import Scenario, ScenarioSpec


class SchonfliesFTCEnv(CoreViews, gym.Env):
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
    Also, every step, `ITAE`, `ITASE`, `IASE` so far (Eq. 45, joint space, without the
    termination charge) and `lost`: at the episode's end (a `TimeLimit` included) the
    final criteria.  `reset` returns `{"scenario": name, "faults": [...]}`: the drawn
    scenario's name (stable per draw: `random-<hash>`, `<family>-<hash>`) and its faults
    as plain data, actuators 1..4 (= a1..a4), each fault with only its kind's fields.

    ## Arguments

    ```python
    import gymnasium as gym
    import schonflies_env  # registers the environment
    env = gym.make("SchonfliesFTC-v0")                       # paper scenario
    env = gym.make("schonflies_env:SchonfliesFTC-v0")        # same, imports the package
    env = gym.make("SchonfliesFTC-v0", scenario="nominal")   # no fault, exact model
    env = gym.make("SchonfliesFTC-v0", scenario="random")    # taxonomy faults, noise
    env = gym.make("SchonfliesFTC-v0", scenario="my_scenario.json")
    env = gym.make("SchonfliesFTC-v0", scenario={"family": "bias-only", "kinds": ["bias"],
                                                 "n_faults": 1, "magnitude": [-2, 2]})
    env = gym.make("SchonfliesFTC-v0", base="anfitsm")       # residual RL on ANFITSM-TDE
    env = gym.make("SchonfliesFTC-v0", base="ctc", agent_period=5, residual_scale=0.2)
    envs = gym.make_vec("SchonfliesFTC-v0", num_envs=64)     # native vector env
    obs, info = env.reset(seed=0, options={"scenario": "paper_nofault"})
    env = gym.make("SchonfliesFTC-v0", config=EnvConfig(base="ctc"))   # envs.config.EnvConfig
    ```

    The arguments are the fields of `schonflies_env.envs.config.EnvConfig` (below; keywords
    given with a `config` replace its fields), plus `render_mode`; `env.config` is the
    configuration an environment was built from.

    * `scenario`: "paper" (default), "paper_nofault", "paper_noisy", "nominal", "random",
      a JSON file, a dict, a `Scenario`, or a scenario family `{"family": name, ...}`
      (`schonflies_env.sim.families.ScenarioFamily`'s schema: kinds, n_faults, magnitude,
      onset, rate, noise_theta, ...; drawn from `np_random` at every reset);
      `reset(options={"scenario": ...})` changes it for this episode and the following
      ones.  A bad one raises `ScenarioError` at once.
    * `base`: "none" (default), "anfitsm", "hsia", "jin", "smc", "ctc" or a
      `controllers.base.Controller`.  `agent_period` k (default 1 without a base, 10 =
      2 ms with one), `residual_scale` α (default 0.3 on SMC/CTC, 0.001 on the
      time-delay bases, only with a base).  `injection`: where the residual enters,
      "torque" (added to the base's command) or "acceleration" (added to Eq. 35's v
      inside a time-delay base's law, α in rad/s²); default per base (docs/rl.md).
    * `fidelity`: the plant's drive train, "ideal" (default: the rigid plant), "industrial",
      "worn" or a dict of the effects' parameters (docs/fidelity.md); the controllers'
      model stays rigid.  None keeps each scenario's own (`Scenario.fidelity`).
      `residual_filter`: T_f [s] of a first-order low pass on the residual, per control
      period (0, the default: none; schonflies_env.envs.residual).  `base_gains`: gains
      of the named base over the project's (e.g. those a trained agent's run pins).
    * `error_bound` (0.2 rad), `reward_scale` (1.0), `effort_weight` (0.0), `nominal`
      (`RobotParams`, the controllers' and the reference's model), `sim` (`SimConfig`),
      `trajectory` (`TrajectoryConfig`), `render_mode` (None or "rgb_array").

    ## Residual mode

    a_j = base(obs_j) + α · clip(a_RL, −1, 1) on every control period j; the base runs at
    L with its own memory, the agent's a_RL is held over k periods (one env step).  With
    a_RL = 0 the episode is exactly the base controller's.  See schonflies_env.envs.residual.

    ## Version History

    * v0: initial release.  0.2.0: registered variants (README table) with
      `max_episode_steps` = the episode's length, criteria in every step's info, scenario
      families, 1-based actuators in scenario dicts; the dynamics and the paper task are
      unchanged.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    @config_signature
    def __init__(self, config: EnvConfig | None = None, *, render_mode: str | None = None,
                 **kwargs: Any) -> None:
        check_render_mode(render_mode, self.metadata)
        spec = kwargs.get("scenario", getattr(config, "scenario", None))
        if isinstance(spec, (list, tuple)):  # (checked first, as before EnvConfig existed)
            raise ScenarioError("scenario of the single env is one spec, not a list (a list "
                                "of specs is for the vector env)")
        config = EnvConfig.from_kwargs(kwargs, config, f"{type(self).__name__}.__init__",
                                       ("render_mode",))
        self.render_mode = render_mode
        self.core = EnvCore(1, config, parallel=False)
        self.action_space = self.core.action_space
        self.observation_space = self.core.observation_space
        self._done = True

    # Read-only views of the core -------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        return self.core.scenarios[0]

    @property
    def scenario_spec(self) -> ScenarioSpec:
        """What the next episodes draw from."""
        return self.core.scenario_specs[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode.  Everything is checked before anything changes: a reset that
        raises leaves the environment as it was (and able to reset)."""
        seed = V.env_seed(seed)
        core = self.core
        opts = core.parse_reset_options(options, vector=False)
        specs = opts.get("scenario")
        spec = core.scenario_specs[0] if specs is None else specs[0]
        if seed is not None:
            rng, rng_seed = seeding.np_random(seed)
        else:
            rng = self.np_random
            saved = rng.bit_generator.state
        try:
            scenarios, noise_seeds = core.draw([spec], [rng])
        except BaseException:
            if seed is None:
                rng.bit_generator.state = saved
            raise
        if seed is not None:
            self._np_random, self._np_random_seed = rng, rng_seed
        obs = core.commit(None, scenarios, noise_seeds, specs)[0]
        self._done = False
        return obs, reset_info(scenarios[0])

    def step(self, action):
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset() first")
        obs, reward, terminated, truncated, info = self.core.step_single(action)
        if terminated or truncated:
            self._done = True
        return obs, reward, terminated, truncated, info

    def render(self):
        """rgb_array: the robot at its true pose, the reference path and the reference's
        current point (matplotlib, offscreen Agg canvas), an (H, W, 3) uint8 array."""
        if self.render_mode != "rgb_array":
            return None
        return self.core.render(0)

    def close(self) -> None:
        self.core.close()


__all__ = ["SchonfliesFTCEnv"]
