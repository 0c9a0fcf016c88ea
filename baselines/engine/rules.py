"""The admissibility rules' per-episode budgets, written once (the tuning procedure and
every record of the engine use them)."""

from __future__ import annotations

import math

from controllers.params import TuningParams
from schonflies_env.sim.scenario import Scenario


def chatter_budget(sc: Scenario, tp: TuningParams) -> float:
    """The chattering budget of one episode: ``chatter_budget`` × max(1, σ_θ̇ /
    ``noise_theta_dot``) on a fault-free episode (the budget was set at that rate noise, and
    a loop's noise-driven ripple grows linearly with σ_θ̇: Hsia's TDC, with no free gain,
    ripples 0.035 N m at σ_θ̇ = 2e-3 and 0.088 N m at 5e-3); NaN (not judged) on an
    episode with a fault, whose torque must move to compensate it (an intermittent 24 N m
    fault toggling ~40 times needs ~0.06 N m per period of any controller that tracks)."""
    if sc.faults:
        return math.nan
    return tp.chatter_budget * max(1.0, sc.noise_theta_dot / tp.noise_theta_dot)


__all__ = ["chatter_budget"]
