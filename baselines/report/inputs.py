"""Reading a results folder: ``records.jsonl`` + ``meta.json`` (+ ``fdi.json``), validated.

The folder is what the evaluation engine writes (one JSON object per episode record, the
schema of ``baselines.engine.records``, read and type-checked by the engine's own reader)
and what the benchmark adds (``fdi.json``).  Every problem is a :class:`ReportInputError`
naming the file, the line or field, and what was expected, before anything is written.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.engine import records as engine_records
from baselines.report.params import SCHEMA
from baselines.suites.benchmark import SUITE_FILE, SUITE_VERSION

META_FIELDS = ("schema", "suite_version", "baseline", "policies")


class ReportInputError(ValueError):
    """A results folder the report cannot read (the message names the file and field)."""


@dataclass(frozen=True)
class Results:
    """A validated results folder."""

    root: Path
    records: list[dict[str, Any]]
    meta: dict[str, Any]
    fdi: dict[str, Any] | None
    suite_hash_ok: bool | None  # meta's suite_sha256 against this checkout's suite file

    @property
    def policies(self) -> list[str]:
        """Policy names in meta.json's order."""
        return [p["name"] for p in self.meta["policies"]]


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ReportInputError(f"{path}: not valid JSON ({exc})") from exc


def read_records(root: Path) -> list[dict[str, Any]]:
    """``root/records.jsonl`` through the engine's reader
    (:func:`baselines.engine.records.read_records`: one validated record per non-blank
    line), as JSON-ready dicts; a (policy, scenario, fidelity) seen twice is refused."""
    try:
        recs, _ = engine_records.read_records(root)
    except (FileNotFoundError, ValueError) as exc:
        raise ReportInputError(str(exc)) from exc
    out = [r.to_dict() for r in recs]
    path = root / engine_records.RECORDS_FILE
    seen = set()
    for i, r in enumerate(out):
        key = (r["policy"], r["scenario"], r["fidelity"])
        if key in seen:
            raise ReportInputError(f"{path}: record {i + 1} repeats (policy, scenario, "
                                   f"fidelity) {key}")
        seen.add(key)
    return out


def read_meta(path: Path) -> dict[str, Any]:
    """``meta.json``: schema and suite version this report reads, a baseline, policies."""
    if not path.is_file():
        raise ReportInputError(f"{path}: missing; expected the run's meta.json (schema "
                               f"{SCHEMA}: suite version, baseline, policies, provenance)")
    meta = _json(path)
    if not isinstance(meta, dict):
        raise ReportInputError(f"{path}: expected a JSON object")
    for name in META_FIELDS:
        if name not in meta:
            raise ReportInputError(f"{path}: lacks the field {name!r} (schema {SCHEMA})")
    if meta["schema"] != SCHEMA:
        raise ReportInputError(f"{path}: field 'schema' is {meta['schema']!r}; this report "
                               f"reads schema {SCHEMA}: re-run the benchmark with this code")
    if meta["suite_version"] != SUITE_VERSION:
        raise ReportInputError(f"{path}: field 'suite_version' is {meta['suite_version']!r}; "
                               f"this code's suite is {SUITE_VERSION!r}: re-run the benchmark")
    pols = meta["policies"]
    if not isinstance(pols, list) or not pols or not all(
            isinstance(p, dict) and isinstance(p.get("name"), str) for p in pols):
        raise ReportInputError(f"{path}: field 'policies' must be a non-empty list of "
                               "objects with a 'name'")
    return meta


def read_results(root: str | Path) -> Results:
    """The validated results folder ``root``.

    :raises ReportInputError: a missing or empty folder or file, a record or meta field of
        the wrong type, another schema or suite version, records of a policy meta.json does
        not list, or a baseline without records.
    """
    root = Path(root)
    if not root.is_dir():
        raise ReportInputError(f"{root}: no such results folder; expected a folder with "
                               "records.jsonl and meta.json (python -m baselines.benchmark "
                               "--out DIR)")
    meta = read_meta(root / "meta.json")
    records = read_records(root)
    names = {p["name"] for p in meta["policies"]}
    unknown = sorted({r["policy"] for r in records} - names)
    if unknown:
        raise ReportInputError(f"{root / 'records.jsonl'}: policies {unknown} are not listed "
                               f"in meta.json 'policies' ({sorted(names)})")
    if meta["baseline"] not in {r["policy"] for r in records}:
        raise ReportInputError(f"{root / 'meta.json'}: field 'baseline' {meta['baseline']!r} "
                               "has no records")
    fdi_path = root / "fdi.json"
    fdi = None
    if fdi_path.is_file():
        fdi = _json(fdi_path)
        for name in ("roc", "auc", "operating_point", "delays_raw_s", "isolation"):
            if name not in fdi:
                raise ReportInputError(f"{fdi_path}: lacks the field {name!r} "
                                       "(baselines.benchmark.fdi)")
    sha = meta.get("suite_sha256")
    ok = None if not sha else sha == hashlib.sha256(SUITE_FILE.read_bytes()).hexdigest()
    return Results(root=root, records=records, meta=meta, fdi=fdi, suite_hash_ok=ok)


__all__ = ["ReportInputError", "Results", "read_meta", "read_records", "read_results"]
