"""The trace format of logged data for the FDI: one episode's Θ, Θ̇ and τ per control period.

A trace file is a NumPy ``.npz`` (``numpy.savez``, no pickled objects) holding:

=============  ==========  ==================================================================
array          shape       meaning
=============  ==========  ==================================================================
``schema``     ()          int, :data:`SCHEMA`
``sample_time`` ()         the control period L [s]; sample k is at t_k = k L
``theta``      (K+1, 4)    measured joint angles Θ_k [rad] (the controller's input)
``theta_dot``  (K+1, 4)    measured joint rates Θ̇_k [rad/s]
``tau``        (K+1, 4)    the saturated command τ_k sent at t_k and held to t_{k+1} [N m]
``meta``       ()          str, a JSON object: ``episode`` (a name), ``faults`` (a list of
                           fault dicts, ``[]`` for a fault-free run: only those calibrate),
                           ``plant`` (the machine or fidelity level), ``controller``,
                           ``gains_sha256`` (None if unknown), ``suite_version`` (None for a
                           user's own run), ``source`` ("engine" or "user")
=============  ==========  ==================================================================

K+1 >= 2 samples, every value finite (a run that was stopped is cut at its last good
sample).  The residual of Eq. 42 is recomputed from a trace (:func:`residual_run`) with the
same compiled kernel the engine runs, so a trace the engine writes calibrates exactly as
the engine's own logs do.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.fdi import TDEResidual
from controllers.fdi_designs import ResidualRun
from controllers.params import FDIParams
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.task import observation as O

SCHEMA = 1
"""Version of the trace format (docs/fdi-calibration.md); bumped on any change of array."""
ARRAYS = ("schema", "sample_time", "theta", "theta_dot", "tau", "meta")
META = ("episode", "faults", "plant", "controller", "gains_sha256", "suite_version", "source")
SUFFIX = ".npz"


class TraceError(ValueError):
    """A trace file that is not one of this format (the message names the file and why)."""


@dataclass(frozen=True)
class Trace:
    """One episode's logged signals (module docstring); ``meta`` as in the file."""

    sample_time: float
    theta: np.ndarray
    theta_dot: np.ndarray
    tau: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def fault_free(self) -> bool:
        return not self.meta.get("faults")

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.theta.shape[0]) * self.sample_time


def check_trace(tr: Trace, where: str) -> Trace:
    """``tr`` if its arrays and meta are of the format; :class:`TraceError` naming ``where``."""
    L = tr.sample_time
    if not (isinstance(L, float) and math.isfinite(L) and L > 0):
        raise TraceError(f"{where}: sample_time must be a finite number > 0 [s], got {L!r}")
    shape = np.shape(tr.theta)
    if len(shape) != 2 or shape[1] != 4 or shape[0] < 2:
        raise TraceError(f"{where}: theta must be (K+1, 4) with K+1 >= 2, got {shape}")
    for name in ("theta", "theta_dot", "tau"):
        a = getattr(tr, name)
        if np.shape(a) != shape:
            raise TraceError(f"{where}: {name} is {np.shape(a)}, theta is {shape}")
        bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
        if bad.size:
            raise TraceError(f"{where}: {name} is not finite at sample {bad[0]} (cut a run "
                             "at its last good sample)")
    missing = [k for k in META if k not in tr.meta]
    if missing:
        raise TraceError(f"{where}: meta lacks {missing} (schema {SCHEMA})")
    if not isinstance(tr.meta["faults"], list):
        raise TraceError(f"{where}: meta 'faults' must be a list (empty: fault-free)")
    return tr


def write_trace(path: str | Path, tr: Trace) -> Path:
    """Write a checked trace (``.npz``; the parent folder is made)."""
    path = Path(path)
    check_trace(tr, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{SUFFIX}")
    np.savez(tmp, schema=np.int64(SCHEMA), sample_time=np.float64(tr.sample_time),
             theta=np.asarray(tr.theta, np.float64), theta_dot=np.asarray(tr.theta_dot,
                                                                           np.float64),
             tau=np.asarray(tr.tau, np.float64), meta=np.str_(json.dumps(tr.meta,
                                                                          sort_keys=True)))
    tmp.replace(path)
    return path


def read_trace(path: str | Path) -> Trace:
    """A trace file, checked (:func:`check_trace`)."""
    path = Path(path)
    if not path.is_file():
        raise TraceError(f"{path}: no such trace file")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ARRAYS if k not in z.files]
            if missing:
                raise TraceError(f"{path}: lacks the array(s) {missing} (a trace holds "
                                 f"{', '.join(ARRAYS)})")
            if int(z["schema"]) != SCHEMA:
                raise TraceError(f"{path}: trace schema {int(z['schema'])}, this code reads "
                                 f"{SCHEMA}")
            meta = json.loads(str(z["meta"]))
            tr = Trace(float(z["sample_time"]), z["theta"], z["theta_dot"], z["tau"],
                       meta if isinstance(meta, dict) else {})
    except (OSError, ValueError, json.JSONDecodeError) as exc:
        if isinstance(exc, TraceError):
            raise
        raise TraceError(f"{path}: not a trace file ({exc})") from exc
    return check_trace(tr, str(path))


def trace_files(folder: str | Path) -> list[Path]:
    """The ``.npz`` files of a folder, sorted (a file given itself is returned alone)."""
    folder = Path(folder)
    if folder.is_file():
        return [folder]
    if not folder.is_dir():
        raise TraceError(f"{folder}: no such trace folder or file")
    files = sorted(p for p in folder.glob(f"*{SUFFIX}") if not p.name.startswith("."))
    if not files:
        raise TraceError(f"{folder}: holds no {SUFFIX} trace file")
    return files


def observations(tr: Trace) -> np.ndarray:
    """(K+1, 1, OBS_DIM) observations the residual reads: Θ, Θ̇, t and τ_{t-L} (the
    reference columns are 0: Eq. 42 does not read them)."""
    k1 = tr.theta.shape[0]
    obs = np.zeros((k1, 1, O.OBS_DIM))
    obs[:, 0, O.THETA] = tr.theta
    obs[:, 0, O.THETA_DOT] = tr.theta_dot
    obs[:, 0, O.TIME] = tr.t
    obs[1:, 0, O.TAU_PREV] = tr.tau[:-1]
    return obs


def residual_run(tr: Trace, nominal: RobotParams | None = None,
                 params: FDIParams | None = None) -> ResidualRun:
    """The filtered residual of Eq. 42 replayed on a trace, with its rates."""
    res = TDEResidual(nominal=nominal, sim=SimConfig(sample_time=tr.sample_time), params=params)
    _, filt = res.run(observations(tr))
    return ResidualRun(t=tr.t, residual=filt[:, 0], theta_dot=np.asarray(tr.theta_dot),
                       alpha=res.alpha)


__all__ = ["ARRAYS", "META", "SCHEMA", "Trace", "TraceError", "check_trace", "observations",
           "read_trace", "residual_run", "trace_files", "write_trace"]
