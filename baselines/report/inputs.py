"""Reading a results folder: ``records.jsonl`` + ``meta.json`` (+ ``fdi.json``), validated.

The folder is what the evaluation engine writes (one JSON object per episode record, the
schema of ``baselines.engine.records``) and what the benchmark adds (``fdi.json``).  Every
problem is a :class:`ReportInputError` naming the file, the line or field, and what was
expected, before anything is written.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.benchmark.suite import SUITE_FILE, SUITE_VERSION
from baselines.report.params import SCHEMA

RECORD_FIELDS = {
    "policy": str, "policy_kind": str, "scenario": str, "track": str, "family": str,
    "kind": str, "path": str, "actuators": list, "fidelity": str, "lost": bool,
    "failed": bool,
}
"""Record fields the report needs, with their JSON types (the others are optional)."""
NUMBER_FIELDS = ("itae_star", "itae", "itase", "iase", "lost_at", "chatter", "chatter_budget",
                 "saturation_share", "wall_time")
"""Numeric record fields (null allowed: not measured, or a failed run)."""
META_FIELDS = ("schema", "suite_version", "baseline", "policies")
TRACKS = ("recoverable", "unrecoverable")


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


def _check_record(r: Any, where: str) -> dict[str, Any]:
    if not isinstance(r, dict):
        raise ReportInputError(f"{where}: expected a JSON object (one episode record)")
    for name, typ in RECORD_FIELDS.items():
        if name not in r:
            raise ReportInputError(f"{where}: record lacks the field {name!r} "
                                   f"(schema {SCHEMA} of baselines.engine.records)")
        if not isinstance(r[name], typ):
            raise ReportInputError(f"{where}: field {name!r} must be a JSON "
                                   f"{typ.__name__}, got {r[name]!r}")
    if r["track"] not in TRACKS:
        raise ReportInputError(f"{where}: field 'track' must be one of {TRACKS}, "
                               f"got {r['track']!r}")
    for name in NUMBER_FIELDS:
        v = r.get(name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v)):
            raise ReportInputError(f"{where}: field {name!r} must be a finite number or "
                                   f"null, got {v!r}")
    if not r["failed"] and r.get("itae_star") is None:
        raise ReportInputError(f"{where}: field 'itae_star' is null but the run did not "
                               "fail ('failed': false)")
    if r["lost"] and r.get("lost_at") is None:
        raise ReportInputError(f"{where}: a lost run needs 'lost_at' (s)")
    return r


def read_records(path: Path) -> list[dict[str, Any]]:
    """``records.jsonl``: one validated record per non-blank line."""
    if not path.is_file():
        raise ReportInputError(f"{path}: missing; expected the evaluation engine's episode "
                               "records, one JSON object per line")
    out = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ReportInputError(f"{path}:{i}: not valid JSON ({exc})") from exc
        out.append(_check_record(rec, f"{path}:{i}"))
    if not out:
        raise ReportInputError(f"{path}: empty; expected at least one episode record")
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
    records = read_records(root / "records.jsonl")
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
