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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``@pytest.mark.full`` tests (a whole published run, minutes of CPU) run only when the
    marker expression names them (``pytest -m full``); otherwise they are skipped, so
    neither the README's command nor the perturbed ``-m stored`` lane runs them."""
    if "full" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="a whole published run: run with -m full")
    for item in items:
        if "full" in item.keywords:
            item.add_marker(skip)
