"""Shared fixtures: the nominal robot and poses sampled over the default workspace (the
helpers behind them are in support.py)."""

from __future__ import annotations

import numpy as np
import pytest
from support import workspace_grid, workspace_samples

from schonflies_env.robot.params import HOME_POSE, RobotParams


@pytest.fixture(scope="session")
def robot() -> RobotParams:
    return RobotParams()


@pytest.fixture(scope="session")
def poses() -> np.ndarray:
    """Home, the workspace grid's corners and interior, and random samples."""
    return np.vstack([HOME_POSE, workspace_grid(4), workspace_samples(200)])
