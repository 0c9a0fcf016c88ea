"""The engine's one record type: one scored episode of one policy, and its files.

Every score of the project is an :class:`EpisodeRecord`: the benchmark's leaderboard, the
tuning's objective, the RL leaderboard, ``baselines.score`` and the training callbacks all
read the records :func:`baselines.engine.evaluate` returns, and :mod:`baselines.stats` turns
them into leaderboards.  A run's records are written as ``records.jsonl`` (one JSON object
per line) beside ``meta.json`` (what was run, on what, by which revision); the schema is
documented in docs/records.md and versioned by :data:`SCHEMA`.

ITAE* (``itae_star``) is the environment's return convention (the episode kernel's
``_post``, :mod:`schonflies_env.task.episode`): ITAE of Eq. 45 up to a loss, and from the
loss to the end of the reference every period charged as if all four joints sat at the error
bound.  It is never recomputed here: a record's ``itae_star`` is ``-return / reward_scale``
of the episode as the kernel summed it.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

SCHEMA = 1
"""Version of the record and meta schema (docs/records.md); bumped on any change of field."""
TRACKS = ("recoverable", "unrecoverable")
KINDS = ("compiled", "python", "sb3", "residual")
"""How a policy ran: a compiled law in the compiled loop; a Python ``Controller`` (or any
object with SB3's ``predict``) on the native vector env; an SB3 model; an SB3 residual agent
on its base controller."""
RECORDS_FILE, META_FILE = "records.jsonl", "meta.json"


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode of one policy on one suite episode (docs/records.md).

    :param policy: display name (pairs records; unique per policy in a run).
    :param scenario: suite episode id (pairs policies).
    :param track: ``"recoverable"`` or ``"unrecoverable"``.
    :param itae_star: ITAE* (module docstring), finite and >= 0 unless ``failed``.
    :param lost: the episode ended by losing the robot; ``lost_at`` its time [s].
    :param failed: the policy broke the episode (non-finite or mis-shaped action, an
        exception); ``failure`` says why; such a record is excluded from statistics.
    :param chatter: mean |Δτ| per control period of the saturated command, worst actuator
        [N m] (k >= 2 to the loss); ``saturation_share`` the largest time an actuator
        spent at the torque limit over the episode's duration (the reference's).
    :param at_loss: a lost run's state at its last sample before the loss:
        ``kinetic_energy`` ½Θ̇ᵀMΘ̇ [J] (nominal inertia) and ``peak_speed`` [rad/s].
    """

    policy: str
    scenario: str
    track: str
    itae_star: float
    lost: bool = False
    lost_at: float | None = None
    itae: float = math.nan
    itase: float = math.nan
    iase: float = math.nan
    itae_task: float = math.nan
    itase_task: float = math.nan
    iase_task: float = math.nan
    policy_spec: str = ""
    policy_kind: str = "compiled"
    split: str = ""
    family: str = ""
    kind: str = ""
    level: int | None = None
    path: str = ""
    actuators: tuple[int, ...] = ()
    fidelity: str = "ideal"
    failed: bool = False
    failure: str | None = None
    chatter: float = math.nan
    chatter_budget: float = math.nan
    saturation_share: float = math.nan
    fdi: dict[str, Any] | None = field(default=None, compare=False)
    at_loss: dict[str, float | None] | None = field(default=None, compare=False)
    wall_time: float = field(default=0.0, compare=False)
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.track not in TRACKS:
            raise ValueError(f"track must be one of {TRACKS}, got {self.track!r}")
        if self.failed:
            return
        if not (math.isfinite(self.itae_star) and self.itae_star >= 0):
            raise ValueError(f"itae_star must be finite and >= 0, got {self.itae_star!r} "
                             f"({self.policy}, {self.scenario})")
        if self.lost and (self.lost_at is None or not math.isfinite(self.lost_at)):
            raise ValueError(f"a lost run needs a finite lost_at ({self.policy}, "
                             f"{self.scenario})")
        if not self.lost and self.lost_at is not None:
            raise ValueError(f"lost_at given for a run that was not lost ({self.policy}, "
                             f"{self.scenario})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: non-finite floats become None."""
        d = asdict(self)
        d["actuators"] = list(self.actuators)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeRecord:
        names = {f.name: f for f in fields(cls)}
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ValueError(f"record has unknown fields {unknown} (schema {SCHEMA})")
        kw = dict(d)
        for k, f in names.items():
            if kw.get(k, 0) is None and f.type in ("float",):
                kw[k] = math.nan
        if kw.get("itae_star") is None:
            kw["itae_star"] = math.nan
        kw["actuators"] = tuple(kw.get("actuators") or ())
        return cls(**kw)


REQUIRED_FIELDS: dict[str, type] = {
    "policy": str, "policy_kind": str, "scenario": str, "track": str, "family": str,
    "kind": str, "path": str, "actuators": list, "fidelity": str, "lost": bool,
    "failed": bool,
}
"""Record fields a ``records.jsonl`` line must carry, with their JSON types (the writer
writes every field; a reader cannot default these)."""
NUMBER_FIELDS = tuple(f.name for f in fields(EpisodeRecord)
                      if f.type in ("float", "float | None"))
"""Numeric record fields: a finite JSON number or null (not measured, or a failed run)."""


def check_record(d: Any, where: str) -> dict[str, Any]:
    """``d``, one decoded ``records.jsonl`` line, if its fields have their JSON types
    (:data:`REQUIRED_FIELDS`, :data:`NUMBER_FIELDS`); :meth:`EpisodeRecord.from_dict` and
    the record's own checks do the rest (unknown fields, track, ``lost_at``).

    :param where: names the line in a message (``path:line``).
    :raises ValueError: the message names ``where``, the field and what was expected.
    """
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a JSON object (one episode record)")
    for name, typ in REQUIRED_FIELDS.items():
        if name not in d:
            raise ValueError(f"{where}: record lacks the field {name!r} "
                             f"(schema {SCHEMA} of baselines.engine.records)")
        if not isinstance(d[name], typ):
            raise ValueError(f"{where}: field {name!r} must be a JSON "
                             f"{typ.__name__}, got {d[name]!r}")
    for name in NUMBER_FIELDS:
        v = d.get(name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v)):
            raise ValueError(f"{where}: field {name!r} must be a finite number or "
                             f"null, got {v!r}")
    if not d["failed"] and d.get("itae_star") is None:
        raise ValueError(f"{where}: field 'itae_star' is null but the run did not "
                         "fail ('failed': false)")
    return d


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder: a reader
    never sees a half-written file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_records(out: str | Path, records: Sequence[EpisodeRecord],
                  meta: dict[str, Any]) -> Path:
    """``out/records.jsonl`` and ``out/meta.json`` (``schema`` and ``n_records`` added)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    body = "".join(json.dumps(r.to_dict(), sort_keys=True) + "\n" for r in records)
    _atomic_write(out / RECORDS_FILE, body)
    doc = {"schema": SCHEMA, **meta, "n_records": len(records)}
    _atomic_write(out / META_FILE, json.dumps(doc, indent=1, sort_keys=True, default=str) + "\n")
    return out / RECORDS_FILE


def _parse(line: str, where: str) -> EpisodeRecord:
    """One ``records.jsonl`` line; every problem a ValueError naming ``where``."""
    try:
        d = json.loads(line)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not valid JSON ({exc})") from exc
    d = check_record(d, where)
    try:
        return EpisodeRecord.from_dict(d)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from exc


def read_records(folder: str | Path) -> tuple[list[EpisodeRecord], dict[str, Any]]:
    """The records and meta of a results folder.

    :raises FileNotFoundError: the folder or one of its two files is missing.
    :raises ValueError: an empty or inconsistent file, a line that is not a record of the
        schema (:func:`check_record`, :class:`EpisodeRecord`'s checks), or another schema
        version (the message names the file, the line and what was expected).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such results folder (expected "
                                f"{RECORDS_FILE} and {META_FILE} from baselines.engine)")
    for name in (RECORDS_FILE, META_FILE):
        if not (folder / name).is_file():
            raise FileNotFoundError(f"{folder / name}: missing (a results folder holds "
                                    f"{RECORDS_FILE} and {META_FILE})")
    meta = json.loads((folder / META_FILE).read_text())
    if meta.get("schema") != SCHEMA:
        raise ValueError(f"{folder / META_FILE}: record schema {meta.get('schema')!r}, "
                         f"expected {SCHEMA} (rerun the benchmark with this version)")
    path = folder / RECORDS_FILE
    recs = [_parse(ln, f"{path}:{i}")
            for i, ln in enumerate(path.read_text().splitlines(), 1) if ln.strip()]
    if not recs:
        raise ValueError(f"{path}: empty; expected at least one episode record")
    if meta.get("n_records") not in (None, len(recs)):
        raise ValueError(f"{folder / RECORDS_FILE}: {len(recs)} records, {META_FILE} says "
                         f"{meta['n_records']} (an interrupted write?)")
    return recs, meta


def scored(records: Iterable[EpisodeRecord]) -> list[EpisodeRecord]:
    """The records that enter statistics (not ``failed``)."""
    return [r for r in records if not r.failed]


__all__ = ["KINDS", "META_FILE", "NUMBER_FIELDS", "RECORDS_FILE", "REQUIRED_FIELDS", "SCHEMA",
           "TRACKS", "EpisodeRecord", "check_record", "read_records", "scored", "write_records"]
