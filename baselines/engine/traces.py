"""The engine's episodes as FDI inputs: their residual runs, and their trace files.

The records (:mod:`baselines.engine.records`) hold per-episode summaries only; the FDI's
calibration needs the signals.  :func:`fdi_runs` runs compiled controllers on episodes with
the TDE residual (Eq. 42) and returns each episode's filtered residual and measured rates
(:class:`controllers.fdi_designs.ResidualRun`, cut at a loss); :func:`write_traces` writes
the same episodes as trace files (:mod:`controllers.fdi_traces`, the format a user's own
logged data comes in), so the engine's own runs calibrate through the user's path too.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.engine.runner import run_suite
from controllers.fdi import TDEResidual
from controllers.fdi_designs import ResidualRun
from controllers.fdi_thresholds import gains_sha256
from controllers.fdi_traces import Trace, write_trace
from controllers.params import FDIParams
from controllers.registry import make_controller
from schonflies_env.sim.fidelity import FidelitySpec, resolve_fidelity
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O
from schonflies_env.task.trajectory import TrajectoryConfig

CHUNK = 48
"""chosen: episodes per run_suite call when the observations are logged (25 columns of
17,501 samples: ~170 MB per call)."""


@dataclass(frozen=True)
class EngineEpisode:
    """What the engine runs for the FDI: an id, a scenario, its reference."""

    id: str
    scenario: Scenario
    trajectory: TrajectoryConfig
    suite_version: str | None = None

    def sha256(self) -> str:
        """SHA-256 of the episode as run (scenario and reference)."""
        doc = {"id": self.id, "scenario": self.scenario.to_dict(),
               "trajectory": repr(self.trajectory)}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _logged(controller: str, eps: Sequence[EngineEpisode], fidelity: FidelitySpec,
            params: FDIParams, logs: tuple[str, ...]) -> tuple[Any, TDEResidual]:
    residual = TDEResidual(params=params)
    res = run_suite({controller: make_controller(controller)}, [e.scenario for e in eps],
                    trajectory=eps[0].trajectory, residual=residual, logs=logs,
                    fidelity=fidelity, progress=False)
    return res, residual


def _batches(eps: Sequence[EngineEpisode]) -> list[list[int]]:
    """Indices of the episodes per run: one reference per run, at most CHUNK episodes."""
    by: dict[str, list[int]] = {}
    for i, e in enumerate(eps):
        by.setdefault(repr(e.trajectory), []).append(i)
    return [idx[lo:lo + CHUNK] for idx in by.values() for lo in range(0, len(idx), CHUNK)]


def _cut(x: np.ndarray, lost: float, L: float) -> np.ndarray:
    """Rows before a loss (NaN from it on in the engine's logs)."""
    return x if np.isnan(lost) else x[: int(round(lost / L))]


def fdi_runs(controller: str, eps: Sequence[EngineEpisode], fidelity: FidelitySpec = None,
             params: FDIParams | None = None) -> list[ResidualRun]:
    """One :class:`ResidualRun` per episode, in order (cut at a loss)."""
    p = params or FDIParams()
    out: dict[int, ResidualRun] = {}
    for idx in _batches(eps):
        res, residual = _logged(controller, [eps[i] for i in idx], fidelity, p,
                                ("obs", "residual"))
        obs = res.logs["obs"][controller]
        filt = res.logs["residual"][controller]
        L = residual.sim.sample_time
        for j, i in enumerate(idx):
            lost = res.loss_time[0, j]
            r = _cut(filt[:, j], lost, L)
            out[i] = ResidualRun(t=np.arange(r.shape[0]) * L, residual=r.copy(),
                                 theta_dot=_cut(obs[:, j, O.THETA_DOT], lost, L).copy(),
                                 alpha=residual.alpha)
    return [out[i] for i in range(len(eps))]


def write_traces(out: str | Path, controller: str, eps: Sequence[EngineEpisode],
                 fidelity: FidelitySpec = None) -> list[Path]:
    """Each episode's trace file ``out/<id>.npz`` (:mod:`controllers.fdi_traces`): the
    measured Θ, Θ̇ and the saturated command per period, cut at a loss; meta names the
    episode, its faults, the plant and the controller with its gains' hash."""
    out = Path(out)
    plant = resolve_fidelity(fidelity).name
    gains = gains_sha256(make_controller(controller))
    paths = []
    for idx in _batches(eps):
        res, residual = _logged(controller, [eps[i] for i in idx], fidelity, FDIParams(),
                                ("obs",))
        obs = res.logs["obs"][controller]
        L = residual.sim.sample_time
        for j, i in enumerate(idx):
            e, o = eps[i], _cut(obs[:, j], res.loss_time[0, j], L)
            # obs row k+1 holds the command sent at t_k; the last one is not observed
            tau = np.vstack([o[1:, O.TAU_PREV], np.zeros((1, 4))])
            meta = {"episode": e.id, "faults": [f.to_dict() for f in e.scenario.faults],
                    "plant": plant, "controller": controller, "gains_sha256": gains,
                    "suite_version": e.suite_version, "source": "engine"}
            paths.append(write_trace(out / f"{e.id}.npz", Trace(
                float(L), o[:, O.THETA].copy(), o[:, O.THETA_DOT].copy(), tau, meta)))
    return paths


__all__ = ["EngineEpisode", "fdi_runs", "write_traces"]
