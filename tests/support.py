"""What many tests share: short references, a model-free PD policy, workspace samples and
central differences.  Importable from every test folder (pytest's ``pythonpath``)."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest

from controllers.base import Controller
from schonflies_env.robot.params import WORKSPACE
from schonflies_env.task import observation as O
from schonflies_env.task.trajectory import TrajectoryConfig

SHORT = TrajectoryConfig(motion_time=0.3, dwell_start=0.05, dwell_end=0.05)
"""A 0.4 s reference: 2,000 control periods (200 agent steps at k = 10)."""
TINY = TrajectoryConfig(motion_time=0.15, dwell_start=0.02, dwell_end=0.03)
"""A 0.2 s reference: 1,000 control periods."""
MEDIUM = TrajectoryConfig(motion_time=1.0, dwell_start=0.1, dwell_end=0.1)
"""A 1.2 s reference: 6,000 control periods, long enough for closed-loop tracking checks."""


@dataclasses.dataclass(frozen=True)
class PDParams:
    kp: float = 200.0
    kd: float = 20.0
    offset: float = 0.0


class PD(Controller):
    """Joint PD on the measured error (no model): a test policy, not a project controller."""

    state_dim = 0

    def __init__(self, kp: float = 200.0, kd: float = 20.0, offset: float = 0.0,
                 params: PDParams | None = None, **kw) -> None:
        super().__init__(**kw)
        self.params = params or PDParams(kp, kd, offset)
        self.kp, self.kd, self.offset = self.params.kp, self.params.kd, self.params.offset

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 0))

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        e = obs[:, O.THETA] - obs[:, O.THETA_D] - self.offset
        ed = obs[:, O.THETA_DOT] - obs[:, O.THETA_DOT_D]
        return -self.kp * e - self.kd * ed


class PD400(PD):
    """The report fixture's user controller (``support:PD400``, re-made from its spec)."""

    def __init__(self, **kw) -> None:
        super().__init__(kp=400.0, kd=20.0, **kw)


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


def config_section(algo: str, trajectory: dict | None = None) -> dict:
    """``algo``'s section of the default training config, moved to random scenarios on
    ``trajectory`` (the default recipe trains on the suite's full-length paper path, too
    long for a test): the suite objective and its normalisation are dropped."""
    from pathlib import Path

    import yaml

    path = Path(__file__).resolve().parents[1] / "baselines" / "rl" / "configs" / "residual.yml"
    sec = yaml.safe_load(path.read_text())[algo]
    sec.pop("reward_normalisation", None)
    sec.pop("suite_path", None)
    sec["env_kwargs"]["scenario"] = "random"
    if trajectory is not None:
        sec["env_kwargs"]["trajectory"] = dict(trajectory)
    return sec


def env_return(name: str, scenario, seed: int = 0) -> tuple[float, dict, bool]:
    """(return, last info, terminated) of one ``gym.make`` episode of a registered controller
    on ``scenario`` with the SHORT reference (the environment's own loop, the yardstick of
    the runner's and the engine's scores)."""
    import gymnasium as gym

    from controllers.registry import make_controller
    from schonflies_env import ENV_ID

    env = gym.make(ENV_ID, scenario=scenario, trajectory=SHORT)
    obs, _ = env.reset(seed=seed)
    ctrl, state, start, ret = make_controller(name), None, True, 0.0
    while True:
        a, state = ctrl.predict(obs, state, np.array([start]))
        start = False
        obs, r, term, trunc, info = env.step(a)
        ret += float(r)
        if term or trunc:
            env.close()
            return ret, info, bool(term)


REPO = Path(__file__).resolve().parents[1]


def export_revision(rev: str, dest: Path) -> Path:
    """The files of revision ``rev`` of this checkout, exported into ``dest`` (``git archive``:
    a tree of that commit built and run on this machine, the repository untouched).

    Without git or without the commit in the history (a shallow clone, an sdist) the test
    skips, and fails under ``CI=true``: CI must run it."""
    import os
    import subprocess

    def unavailable(why: str) -> None:
        msg = f"revision {rev} cannot be exported ({why}); clone the full history"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)

    try:
        ok = subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", f"{rev}^{{commit}}"],
                            capture_output=True).returncode == 0
    except OSError as e:
        unavailable(f"no git: {e}")
    if not ok:
        unavailable("not in this checkout's history")
    dest.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", rev],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


SOFT_PD = PD(kp=100.0, kd=10.0)
"""Two instances of one class (``support:SOFT_PD``, ``support:STIFF_PD``): each labelled by
its name in the module, not twice by its class's."""
STIFF_PD = PD(kp=800.0, kd=20.0)
LABELLED_PD = PD(kp=300.0)
LABELLED_PD.label = "my PD (kp 300)"  # type: ignore[attr-defined]
