"""Versioned gains files: what the fair tuning (:mod:`baselines.tuning`) chose for one
controller, with everything needed to reproduce and audit it.  The shipped ones live in
``controllers/gains/NAME.json``; :mod:`controllers.params` takes its tuned defaults from them
(no hand copy) and the registry reports them as a controller's stored gains.

A file (``schema`` 1) holds: ``controller``, ``gains`` (name -> value), ``suite_version`` and
``suite_sha256`` (of the suite file the tuning read), ``train_episodes`` (ids), ``seed``,
``budget`` (population, generations, evaluations, optimiser seeds), ``objective``
(its definition and value on train), ``rules`` (every admissibility rule on train and
validation), ``validation`` (the objective there), ``git_revision``, ``date``, ``command``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from schonflies_env.robot.errors import ParameterError

GAINS_DIR = Path(__file__).with_name("gains")
SCHEMA = 1
REQUIRED = ("schema", "controller", "gains", "suite_version", "suite_sha256",
            "train_episodes", "seed", "budget", "objective", "rules", "validation",
            "git_revision", "date")


def gains_path(name: str, directory: Path | None = None) -> Path:
    """Where controller ``name``'s gains file lives (``directory`` or the shipped one)."""
    return (directory or GAINS_DIR) / f"{name}.json"


def check_gains_file(doc: dict[str, Any], where: str = "gains file") -> dict[str, Any]:
    """``doc`` if it is a schema-1 gains file with finite gains.

    :raises ParameterError: naming the missing or bad field.
    """
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise ParameterError(f"{where}: missing field(s) {missing}")
    if doc["schema"] != SCHEMA:
        raise ParameterError(f"{where}: schema {doc['schema']!r}, this code reads {SCHEMA}")
    for k, v in doc["gains"].items():
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ParameterError(f"{where}: gain {k!r} must be a finite number, got {v!r}")
    return doc


def read_gains_file(path: Path) -> dict[str, Any]:
    """A gains file, checked (:func:`check_gains_file`)."""
    if not path.is_file():
        raise ParameterError(f"gains file {path} does not exist")
    return check_gains_file(json.loads(path.read_text()), str(path))


def write_gains_file(path: Path, doc: dict[str, Any]) -> Path:
    """Write a checked gains file (sorted keys, one field per line), whole or not at all."""
    check_gains_file(doc, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)
    return path


def shipped(name: str, key: str) -> float:
    """The shipped tuned value of gain ``key`` of controller ``name`` (a params default).

    :raises ParameterError: no shipped file, or it lacks the gain.
    """
    doc = read_gains_file(gains_path(name))
    if key not in doc["gains"]:
        raise ParameterError(f"{gains_path(name)}: no gain {key!r} (has {sorted(doc['gains'])})")
    return float(doc["gains"][key])


def has(name: str, key: str) -> bool:
    """Whether the shipped gains file of ``name`` exists and holds gain ``key`` (a law whose
    gain was never tuned keeps its paper value)."""
    try:
        return key in read_gains_file(gains_path(name))["gains"]
    except ParameterError:
        return False


def provenance(name: str) -> str:
    """The provenance string of a gain taken from the shipped file of ``name``."""
    try:
        doc = read_gains_file(gains_path(name))
    except ParameterError:
        return "tuned: controllers/gains (file missing)"
    b = doc["budget"]
    # the seeds run: the first ones and any further ones until they agreed
    runs = len((doc.get("convergence") or {}).get("J") or b.get("seeds", [1]))
    return (f"tuned: controllers/gains/{name}.json (python -m baselines.tuning --controller "
            f"{name}; {b.get('evaluations', '?')} evaluations over {runs} "
            f"optimiser seeds, suite {doc['suite_version']}, {doc['date'][:10]})")


__all__ = ["GAINS_DIR", "SCHEMA", "check_gains_file", "gains_path", "has", "provenance",
           "read_gains_file", "shipped", "write_gains_file"]
