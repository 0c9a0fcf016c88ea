"""Yardsticks measured in the same run as a benchmark: MuJoCo and gymnasium's Pendulum-v1.

* MuJoCo's real-time factor (simulated s per wall s) on the same mechanism
  (schonflies_env/robot/mujoco_model.py): open loop from the home pose, RK4 at dt = 1e-4,
  ``mj_step`` in compiled loops.  dt = 1e-4 is generous to MuJoCo: there its 1 s
  trajectory is within 2e-9 of the plant's, a gap that is its constraint compliance and
  shrinks only as dt^2 (tests/robot/test_mujoco.py), while the plant at h = 0.2 ms is within
  ~3e-14 of its converged solution.  A speed in control steps/s becomes simulated s/s
  by x L; its ratio to MuJoCo is that divided by MuJoCo's simulated s/s.
* MuJoCo's ``mj_forward`` rate: the yardstick for one forward-dynamics evaluation.
* Pendulum-v1: ``env.step`` of ``gym.make("Pendulum-v1")`` with a fixed action.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from schonflies_env.robot.params import RobotParams

MJ_DT = 1e-4
SKIP_MSG = ('mujoco is not installed: the "vs MuJoCo" column is skipped '
            '(pip install -e ".[mujoco]")')


class Yardsticks:
    """Measures once, formats ratios for every row."""

    def __init__(self, quick: bool = False) -> None:
        self.quick = quick
        self.mujoco_rtf: float | None = None
        self.mujoco_forward: float | None = None
        self.mujoco_version = ""
        try:
            import mujoco

            from schonflies_env.robot import mujoco_model as mm
        except ImportError:
            self.mm = None
        else:
            self.mm = mm
            self.mujoco_version = mujoco.__version__
        self.pendulum = pendulum_rate(5_000 if quick else 50_000)
        if self.mm is not None:
            self.mujoco_rtf = self.mm.realtime_factor(RobotParams(), seconds=0.5 if quick
                                                      else 2.0, dt=MJ_DT, integrator="RK4")
            self.mujoco_forward = mujoco_forward_rate(self.mm, 5_000 if quick else 50_000)

    def header(self) -> str:
        lines = [f"Yardsticks (same run): Pendulum-v1 gym.make env.step "
                 f"{self.pendulum:,.0f} steps/s"]
        if self.mm is None:
            lines.append(SKIP_MSG)
        else:
            lines.append(
                f"MuJoCo {self.mujoco_version} on the same mechanism: real-time factor "
                f"{self.mujoco_rtf:.2f} simulated s / wall s (RK4, dt = {MJ_DT:g} s, open "
                f"loop); mj_forward {self.mujoco_forward:,.0f} evals/s")
        return "\n".join(lines)

    def vs_mujoco_sim(self, sim_per_wall: float) -> str:
        """Ratio of a simulated-s/s rate to MuJoCo's real-time factor."""
        if self.mujoco_rtf is None:
            return "skipped"
        return _x(sim_per_wall / self.mujoco_rtf)

    def vs_mujoco_evals(self, evals_per_s: float) -> str:
        if self.mujoco_forward is None:
            return "skipped"
        return _x(evals_per_s / self.mujoco_forward)

    def vs_pendulum(self, steps_per_s: float) -> str:
        return _x(steps_per_s / self.pendulum)


def _x(ratio: float) -> str:
    return f"{ratio:,.1f}x" if ratio >= 10 else f"{ratio:.3g}x"


def pendulum_rate(n: int, repeats: int = 3) -> float:
    """env.step/s of gym.make('Pendulum-v1') (its default wrappers), fixed action."""
    env = gym.make("Pendulum-v1")
    a = np.array([0.5], dtype=np.float32)
    best = 0.0
    for _ in range(repeats):
        env.reset(seed=0)
        step = env.step
        t0 = time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = step(a)
            if term or trunc:
                env.reset()
        best = max(best, n / (time.perf_counter() - t0))
    env.close()
    return best


def mujoco_forward_rate(mm, n: int, repeats: int = 3) -> float:
    """mj_forward/s on the mechanism at the home pose (one constrained acceleration)."""
    import mujoco

    from schonflies_env.robot.params import HOME_POSE

    model = mm.build_model(RobotParams())
    data = mujoco.MjData(model)
    mm.set_state(model, data, HOME_POSE, np.full(4, 0.1), RobotParams())
    fwd = mujoco.mj_forward
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fwd(model, data)
        best = max(best, n / (time.perf_counter() - t0))
    return best
