"""Versioned FDI thresholds files: a detector calibrated on fault-free episodes (Eq. 43),
with everything needed to audit it and to refuse it where it does not apply.

A file (``schema`` 1, JSON) holds: ``design`` (:mod:`controllers.fdi_designs`), ``values``
(``thresholds`` Z (4,), ``peak`` (4,) the largest fault-free score per actuator, ``model``
the design's fitted numbers), ``plant`` (the fidelity level or the user's machine),
``source`` (``suite`` or ``traces``), ``suite_version`` and ``suite_sha256`` (None for a
user's traces), ``split``, ``episodes`` (each ``id`` and ``sha256`` of what was run or
read), ``controller`` and ``gains_sha256`` (of the gains it ran with), ``fdi_params``
(:class:`~controllers.params.FDIParams`), ``design_params``
(:class:`~controllers.params.FDIDesignParams`), ``sample_time``, ``rule``, ``date``,
``command``.  A file made for another suite, plant, controller, gains, design or FDI
parameters is refused by :func:`check_match` with the field named.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from controllers.fdi_designs import Design, ResidualRun, design
from controllers.params import FDIDesignParams, FDIParams
from schonflies_env.robot.errors import ParameterError

SCHEMA = 1
REQUIRED = ("schema", "design", "values", "plant", "source", "suite_version", "suite_sha256",
            "split", "episodes", "controller", "gains_sha256", "fdi_params", "design_params",
            "sample_time", "rule", "date", "command")
RULE = ("Z_i = max(FDIDesignParams.calibration_margin * max over the episodes and "
        "t >= warmup of the design's score s_i, floor) (Eq. 43's rule; the margin chosen on "
        "the validation split, baselines.benchmark.fdi_margin)")
COMMON = ("calibration_margin",)
"""The :class:`FDIDesignParams` fields :func:`calibrate` reads for every design: a file is
compared on them whatever its design (besides the design's own ``uses``)."""


class ThresholdsError(ParameterError):
    """A thresholds file that is malformed, or made for something else than its use."""


def gains_sha256(ctrl: Any) -> str:
    """SHA-256 of a controller's gains: its compiled gain vector (every gain the law runs
    with), else the repr of its params."""
    g = getattr(ctrl, "gains", None)
    data = (np.ascontiguousarray(g, dtype=np.float64).tobytes() if g is not None
            else repr(getattr(ctrl, "params", ctrl)).encode())
    return hashlib.sha256(data).hexdigest()


def scores_peak(d: Design, runs: Sequence[ResidualRun], model: dict[str, Any],
                p: FDIParams, dp: FDIDesignParams) -> np.ndarray:
    """(4,) the largest score of each actuator over the runs."""
    return np.max([d.score(r, model, p, dp).max(axis=0) for r in runs], axis=0)


def calibrate(design_name: str, runs: Sequence[ResidualRun], episodes: Sequence[dict[str, str]],
              *, plant: str, controller: str, gains: str, source: str, command: str,
              sample_time: float, suite_version: str | None = None,
              suite_sha256: str | None = None, split: str | None = None,
              params: FDIParams | None = None,
              design_params: FDIDesignParams | None = None) -> dict[str, Any]:
    """A thresholds document from fault-free runs (one per entry of ``episodes``).

    :raises ThresholdsError: fewer than ``design_params.min_episodes`` runs.
    """
    p, dp = params or FDIParams(), design_params or FDIDesignParams()
    d = design(design_name)
    if len(runs) != len(episodes):
        raise ValueError("one episode entry per run")
    if len(runs) < dp.min_episodes:
        raise ThresholdsError(
            f"too few fault-free episodes to calibrate: {len(runs)} < {dp.min_episodes} "
            "(FDIDesignParams.min_episodes: with fewer, the largest fault-free peak does not "
            "bound a new run's at 5 %)")
    model = d.fit(runs, p, dp)
    peak = scores_peak(d, runs, model, p, dp)
    thr = np.maximum(dp.calibration_margin * peak, d.floor(p, dp))
    if not np.all(np.isfinite(thr)):
        raise ThresholdsError(f"calibration gave non-finite thresholds {thr.tolist()}")
    return check_thresholds({
        "schema": SCHEMA, "design": d.name,
        "values": {"thresholds": thr.tolist(), "peak": peak.tolist(), "model": model,
                   "unit": d.unit},
        "plant": plant, "source": source, "suite_version": suite_version,
        "suite_sha256": suite_sha256, "split": split, "episodes": list(episodes),
        "controller": controller, "gains_sha256": gains, "fdi_params": asdict(p),
        "design_params": asdict(dp), "sample_time": float(sample_time), "rule": RULE,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "command": command})


def check_thresholds(doc: Any, where: str = "thresholds file") -> dict[str, Any]:
    """``doc`` if it is a schema-1 thresholds document (4 finite positive thresholds)."""
    if not isinstance(doc, dict):
        raise ThresholdsError(f"{where}: expected a JSON object")
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise ThresholdsError(f"{where}: missing field(s) {missing}")
    if doc["schema"] != SCHEMA:
        raise ThresholdsError(f"{where}: schema {doc['schema']!r}, this code reads {SCHEMA}")
    design(doc["design"])
    v = doc["values"]
    for key in ("thresholds", "peak"):
        x = v.get(key) if isinstance(v, dict) else None
        if not (isinstance(x, list) and len(x) == 4 and all(
                isinstance(a, (int, float)) and math.isfinite(a) and a >= 0 for a in x)):
            raise ThresholdsError(f"{where}: values.{key} must be 4 finite numbers >= 0, "
                                  f"got {x!r}")
    if not isinstance(doc["episodes"], list) or not doc["episodes"]:
        raise ThresholdsError(f"{where}: episodes must list the calibration episodes")
    return doc


def read_thresholds(path: str | Path) -> dict[str, Any]:
    """A thresholds file, checked (:func:`check_thresholds`)."""
    path = Path(path)
    if not path.is_file():
        raise ThresholdsError(f"thresholds file {path} does not exist")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ThresholdsError(f"{path}: not JSON ({exc})") from exc
    return check_thresholds(doc, str(path))


def write_thresholds(path: str | Path, doc: dict[str, Any]) -> Path:
    """Write a checked thresholds file (sorted keys), whole or not at all."""
    path = Path(path)
    check_thresholds(doc, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)
    return path


def check_match(doc: dict[str, Any], where: str = "thresholds file", **expected: Any) -> None:
    """Refuse a thresholds document made for something else than its use.

    :param expected: any of ``suite_version``, ``suite_sha256``, ``plant``, ``controller``,
        ``gains_sha256``, ``design``, ``sample_time``, ``fdi_params`` (an
        :class:`FDIParams`) and ``design_params`` (an :class:`FDIDesignParams`: the fields
        every calibration uses, :data:`COMMON`, and those the file's design uses are
        compared); None skips a field.
    :raises ThresholdsError: naming the first field that differs, the file's value and the
        expected one.
    """
    for key, want in expected.items():
        if want is None:
            continue
        got = doc.get(key)
        if key == "fdi_params":
            want = asdict(want)
        elif key == "design_params":
            uses = (*COMMON, *design(doc["design"]).uses)
            got = {k: (got or {}).get(k) for k in uses}
            want = {k: getattr(want, k) for k in uses}
        elif key == "suite_sha256" and doc.get("source") != "suite":
            continue  # a user's traces come from no suite
        elif key == "suite_version" and doc.get("source") != "suite":
            continue
        if got != want and not (isinstance(got, float) and isinstance(want, float)
                                and math.isclose(got, want, rel_tol=1e-12)):
            raise ThresholdsError(
                f"{where}: made for {key} = {got!r}, but it is used with {key} = {want!r}; "
                "calibrate for this use (schonflies calibrate) instead")


class Detector:
    """A calibrated detector: a design with its thresholds document; ``score(run)`` and
    ``alarms(run)`` = score > Z on one :class:`ResidualRun` (a score exactly at Z does not
    alarm); ``margin`` the factor its thresholds were calibrated with."""

    def __init__(self, doc: dict[str, Any], params: FDIParams | None = None,
                 design_params: FDIDesignParams | None = None) -> None:
        self.doc = check_thresholds(doc)
        self.design = design(doc["design"])
        self.params = params or FDIParams()
        self.design_params = design_params or FDIDesignParams()
        check_match(doc, fdi_params=self.params, design_params=self.design_params)
        self.thresholds = np.asarray(doc["values"]["thresholds"], dtype=np.float64)
        self.margin = float(self.design_params.calibration_margin)

    @classmethod
    def from_file(cls, path: str | Path, **expected: Any) -> Detector:
        """The detector of a thresholds file, checked against ``expected``
        (:func:`check_match`)."""
        doc = read_thresholds(path)
        check_match(doc, str(path), **expected)
        return cls(doc)

    def score(self, run: ResidualRun) -> np.ndarray:
        return self.design.score(run, self.doc["values"]["model"], self.params,
                                 self.design_params)

    def alarms(self, run: ResidualRun) -> np.ndarray:
        """(K+1, 4) booleans s_i > Z_i."""
        return self.score(run) > self.thresholds


__all__ = ["COMMON", "RULE", "SCHEMA", "Detector", "ThresholdsError", "calibrate", "check_match",
           "check_thresholds", "gains_sha256", "read_thresholds", "scores_peak",
           "write_thresholds"]
