"""Named errors of the model: a caller can tell an unreachable pose from a singular one."""

from __future__ import annotations


class SchonfliesError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(SchonfliesError, ValueError):
    """A parameter is out of its physical range (negative mass, zero length, ...)."""


class UnreachablePoseError(SchonfliesError, ValueError):
    """Inverse kinematics has no real solution: the pose is outside the workspace (Eq. 3)."""


class SingularPoseError(SchonfliesError, ValueError):
    """The pose is at (or numerically at) a parallel or serial singularity of J_X / J_theta."""


class ForwardKinematicsError(SchonfliesError, RuntimeError):
    """Newton's method for forward kinematics did not converge."""


class ScenarioError(SchonfliesError, ValueError):
    """A scenario (faults, uncertainty, noise) is malformed or names an unknown fault type."""
