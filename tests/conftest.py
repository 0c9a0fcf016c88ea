"""Shared fixtures: the nominal robot and poses sampled over the default workspace."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from schonflies_env.robot.params import HOME_POSE, WORKSPACE, RobotParams


def workspace_grid(n: int = 4) -> np.ndarray:
    """Poses on an n^4 grid spanning the default workspace (corners included)."""
    axes = [np.linspace(*WORKSPACE[k], n) for k in ("x", "y", "z", "psi")]
    return np.array(list(itertools.product(*axes)))


def workspace_samples(n: int, seed: int = 0) -> np.ndarray:
    """n poses drawn uniformly in the default workspace."""
    rng = np.random.default_rng(seed)
    lo = np.array([WORKSPACE[k][0] for k in ("x", "y", "z", "psi")])
    hi = np.array([WORKSPACE[k][1] for k in ("x", "y", "z", "psi")])
    return lo + (hi - lo) * rng.random((n, 4))


def d_dtheta(f, theta: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of f(theta) with respect to each joint, stacked on a last axis:
    for theta (n, 4) and f -> (n, ...), the result is (n, ..., 4)."""
    cols = []
    for k in range(4):
        d = np.zeros(4)
        d[k] = h
        cols.append((f(theta + d) - f(theta - d)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.fixture(scope="session")
def robot() -> RobotParams:
    return RobotParams()


@pytest.fixture(scope="session")
def poses() -> np.ndarray:
    """Home, the workspace grid's corners and interior, and random samples."""
    return np.vstack([HOME_POSE, workspace_grid(4), workspace_samples(200)])
