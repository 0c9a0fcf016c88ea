"""What a worker loads once, before its first task (the executors' default warm-up).

numba keeps the compiled kernels on disk (``__pycache__``); a fresh process loads them on
its first call (compiles them if that node's cache is cold, ~22 s once).  One tiny episode
through the compiled closed loop makes every worker pay this in its start, not in a task.
"""

from __future__ import annotations

WARM_TRAJECTORY = {"motion_time": 0.02, "dwell_start": 0.01, "dwell_end": 0.01}
"""chosen: the warm-up's reference, 0.04 s (200 periods): enough to call every kernel
of the closed loop once."""


def kernels() -> None:
    """Load the closed loop's kernels (one episode of one controller, 200 periods)."""
    from baselines.engine.runner import run_suite
    from controllers.registry import make_controller
    from schonflies_env.sim.scenario import named_scenario
    from schonflies_env.task.trajectory import TrajectoryConfig

    run_suite({"ctc": make_controller("ctc")}, [named_scenario("paper_nofault")],
              trajectory=TrajectoryConfig(**WARM_TRAJECTORY), progress=False)


__all__ = ["WARM_TRAJECTORY", "kernels"]
