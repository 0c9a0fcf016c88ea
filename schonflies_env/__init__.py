"""Schönflies FTC: a Gymnasium benchmark for fault-tolerant control of a Schönflies robot.

Importing the package registers ``SchonfliesFTC-v0`` with Gymnasium (once, however
often it is imported or reloaded), with a native vector environment, so that

    gym.make("SchonfliesFTC-v0")                     # after `import schonflies_env`
    gym.make("schonflies_env:SchonfliesFTC-v0")      # imports the package itself
    gym.make_vec("SchonfliesFTC-v0", num_envs=64)    # SchonfliesFTCVectorEnv
"""

from gymnasium.envs.registration import register, registry

from schonflies_env.robot import numba_threads  # noqa: F401  (before any numba kernel is threaded)
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.scenario import Scenario

ENV_ID = "SchonfliesFTC-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="schonflies_env.envs.env:SchonfliesFTCEnv",
        vector_entry_point="schonflies_env.envs.vector_env:SchonfliesFTCVectorEnv",
    )

__all__ = ["ENV_ID", "RobotParams", "Scenario", "SimConfig"]
__version__ = "0.2.0"
