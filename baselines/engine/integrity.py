"""The shipped agents' checksums: a folder of shipped runs (``baselines/rl/trained/``) holds
``index.json``, the SHA-256 of every file of every run in it, and a loader verifies a run
against it before it unpickles anything.

An integrity check against a damaged or swapped file, not a security boundary: an SB3 zip, a
run directory and a ``package.module:Object`` policy all execute code when loaded
(cloudpickle, imports), so score only what you trust.  A run directory outside such a folder
(a user's own ``train.py`` run: no ``index.json`` beside it) loads unverified.

    python -m baselines.rl.ship --index baselines/rl/trained    # rewrite the index
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

INDEX = "index.json"
SCHEMA = 1


class IntegrityError(ValueError):
    """A shipped run's file differs from its checksum, is missing, or is not indexed."""


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def run_files(run: Path) -> dict[str, str]:
    """{file name relative to the run: SHA-256} of every file of a run directory."""
    return {p.relative_to(run).as_posix(): sha256_file(p)
            for p in sorted(run.rglob("*")) if p.is_file()}


SUMMARY_KEYS = ("algo", "base", "expert", "seed", "timesteps_done")


def summary(run: Path) -> dict[str, Any]:
    """What the index says of a run besides its files (from its run.json)."""
    meta = json.loads((run / "run.json").read_text())
    return {k: meta.get(k) for k in SUMMARY_KEYS if meta.get(k) is not None}


OWN = ("schema", "note", "runs")
"""The index's own top-level keys; any other (e.g. a note on measured numbers) is kept."""


def build_index(folder: Path, previous: dict[str, Any] | None = None) -> dict[str, Any]:
    """The index of every run directory (a folder with a run.json) in ``folder``.

    ``previous`` (the index as it was): what it says beyond the checksums and the run.json
    summary -- a run's measured numbers (``baselines.rl.shelf``), a top-level note -- is
    kept for the runs still there, so that re-shipping one run does not drop the numbers
    recorded for the others."""
    previous = previous or {}
    old_runs = previous.get("runs", {})
    runs = sorted(p for p in folder.iterdir() if (p / "run.json").is_file())
    entries = {}
    for r in runs:
        own = {**summary(r), "files": run_files(r)}
        kept = {k: v for k, v in old_runs.get(r.name, {}).items()
                if k not in own and k not in SUMMARY_KEYS}
        entries[r.name] = {**kept, **own}
    return {**{k: v for k, v in previous.items() if k not in OWN},
            "schema": SCHEMA,
            "note": "SHA-256 of every shipped file: an integrity check against damaged or "
                    "swapped files, not a security boundary (loading runs code)",
            "runs": entries}


def read_index(folder: Path) -> dict[str, Any] | None:
    """``folder``'s index as stored, or None without one."""
    path = folder / INDEX
    return json.loads(path.read_text()) if path.is_file() else None


def write_index(folder: Path, extra: dict[str, dict[str, Any]] | None = None) -> Path:
    """(Re)write ``folder``'s index, keeping what the old one said beyond the checksums
    (:func:`build_index`); ``extra``: {run name: keys to set on its entry}."""
    index = build_index(folder, read_index(folder))
    for name, keys in (extra or {}).items():
        if name not in index["runs"]:
            raise KeyError(f"{folder}: no run {name!r} to annotate")
        index["runs"][name].update(keys)
    path = folder / INDEX
    path.write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
    return path


def verify_run(run: Path) -> bool:
    """Check a run directory against the index of the folder it sits in.  False: no index
    there (a user's own run, loaded as it is); True: every file matches.

    :raises IntegrityError: the index does not list the run, or a file is missing, extra,
        or differs from its checksum."""
    run = Path(run).resolve()
    index_path = run.parent / INDEX
    if not index_path.is_file():
        return False
    index = json.loads(index_path.read_text())
    entry = index.get("runs", {}).get(run.name)
    if entry is None:
        raise IntegrityError(f"{run}: sits in a folder of shipped runs ({index_path}) but its "
                             "index does not list it; rewrite the index after shipping "
                             "(python -m baselines.rl.ship --index FOLDER)")
    want, have = entry["files"], run_files(run)
    bad = sorted(f for f in set(want) | set(have) if want.get(f) != have.get(f))
    if bad:
        raise IntegrityError(f"{run}: files differ from the shipped checksums ({index_path}): "
                             f"{bad}; a damaged or swapped file is not loaded")
    return True


__all__ = ["INDEX", "IntegrityError", "build_index", "read_index", "run_files", "verify_run",
           "write_index"]
