"""Schönflies FTC: a Gymnasium benchmark for fault-tolerant control of a Schönflies robot.

Importing the package registers the variants of :data:`VARIANTS` with Gymnasium (once,
however often it is imported or reloaded), each with a native vector environment, so that

    gym.make("SchonfliesFTC-v0")                     # after `import schonflies_env`
    gym.make("schonflies_env:SchonfliesFTC-v0")      # imports the package itself
    gym.make_vec("SchonfliesFTC-v0", num_envs=64)    # SchonfliesFTCVectorEnv
    gym.make("SchonfliesFTC-Residual-CTC-v0")        # the RL recipe of docs/rl.md on CTC

Every id has ``max_episode_steps`` = its default episode's length in agent steps, so the
``TimeLimit`` that ``gym.make`` adds truncates at the same step as the environment itself
(the end of the reference); the info of every step carries ITAE, ITASE, IASE and lost, so
the last info holds them whichever truncates.
"""

from typing import Any

from gymnasium.envs.registration import register, registry

from schonflies_env.robot import numba_threads  # noqa: F401  (before any numba kernel is threaded)
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.scenario import Scenario

ENV_ID = "SchonfliesFTC-v0"

CONTROL_STEPS = 17_500
"""Agent steps of a default episode at k = 1: the 3.5 s reference at L = 0.2 ms
(TrajectoryConfig, SimConfig; tests/envs/test_registration.py checks it against the env)."""
RESIDUAL_PERIOD = 10
"""The recipe's agent period k (baselines/rl/configs/residual.yml, docs/rl.md): 2 ms."""
RESIDUAL_STEPS = CONTROL_STEPS // RESIDUAL_PERIOD
RESIDUAL_REWARD_SCALE = 100.0
"""The recipe's reward scale c (docs/rl.md, "Reward")."""

_RESIDUAL_SCALE = {"anfitsm": 0.001, "smc": 0.3, "ctc": 0.3}
"""The recipe's α per base (residual.yml: 0.3, and 0.001 on the TDE base ANFITSM-TDE)."""
_RESIDUAL_LABEL = {"anfitsm": "ANFITSM", "smc": "SMC", "ctc": "CTC"}

VARIANTS: dict[str, dict[str, Any]] = {
    ENV_ID: {"kwargs": {}, "max_episode_steps": CONTROL_STEPS,
             "doc": "the paper's task: Eq. 44 fault on all actuators at 1.5 s, the policy "
                    "commands torque at L (score analytic controllers)"},
    "SchonfliesFTC-NoFault-v0": {
        "kwargs": {"scenario": "paper_nofault"}, "max_episode_steps": CONTROL_STEPS,
        "doc": "the paper's plant (uncertainty) without the fault: tracking alone"},
    "SchonfliesFTC-Random-v0": {
        "kwargs": {"scenario": "random"}, "max_episode_steps": CONTROL_STEPS,
        "doc": "random faults of the taxonomy (0-2 actuators), uncertainty, wrench, noise, "
               "drawn at every reset"},
    "SchonfliesFTC-Noisy-v0": {
        "kwargs": {"scenario": "paper_noisy"}, "max_episode_steps": CONTROL_STEPS,
        "doc": "the paper's task with encoder-level sensor noise (FDI under noise)"},
    "SchonfliesFTC-Industrial-v0": {
        "kwargs": {"fidelity": "industrial"}, "max_episode_steps": CONTROL_STEPS,
        "doc": "the paper's task on a well-kept geared drive train (reflected inertia, "
               "friction, torque loop, one period of delay, 20-bit encoder; docs/fidelity.md)"},
    "SchonfliesFTC-Worn-v0": {
        "kwargs": {"fidelity": "worn"}, "max_episode_steps": CONTROL_STEPS,
        "doc": "the paper's task on a worn drive train (3x friction, slow torque loop, longer "
               "delays, 16-bit encoder; docs/fidelity.md)"},
}
for _base, _alpha in _RESIDUAL_SCALE.items():
    VARIANTS[f"SchonfliesFTC-Residual-{_RESIDUAL_LABEL[_base]}-v0"] = {
        "kwargs": {"base": _base, "agent_period": RESIDUAL_PERIOD, "residual_scale": _alpha,
                   "reward_scale": RESIDUAL_REWARD_SCALE, "scenario": "random"},
        "max_episode_steps": RESIDUAL_STEPS,
        "doc": f"residual RL on {_RESIDUAL_LABEL[_base]} with the recipe of docs/rl.md "
               f"(k = {RESIDUAL_PERIOD}, α = {_alpha}, reward × {RESIDUAL_REWARD_SCALE:g}, "
               "random scenarios)"}

for _id, _v in VARIANTS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="schonflies_env.envs.env:SchonfliesFTCEnv",
            vector_entry_point="schonflies_env.envs.vector_env:SchonfliesFTCVectorEnv",
            max_episode_steps=_v["max_episode_steps"],
            kwargs=dict(_v["kwargs"]),
        )

__all__ = ["ENV_ID", "VARIANTS", "RobotParams", "Scenario", "SimConfig"]
__version__ = "0.3.0"
