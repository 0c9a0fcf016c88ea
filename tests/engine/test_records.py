"""The engine's results-folder reader (baselines.engine.records): what it writes it reads
back, and a bad line is refused with its file, line and field."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from baselines.engine.records import EpisodeRecord, read_records, write_records


def _folder(tmp_path: Path) -> Path:
    recs = [EpisodeRecord("ctc", "s1", "recoverable", 0.5, chatter=0.1),
            EpisodeRecord("ctc", "s2", "unrecoverable", 2.0, lost=True, lost_at=1.25),
            EpisodeRecord("smc", "s1", "recoverable", math.nan, failed=True, failure="boom")]
    write_records(tmp_path, recs, {"what": "test"})
    return tmp_path


def test_what_is_written_is_read(tmp_path: Path) -> None:
    recs, meta = read_records(_folder(tmp_path))
    assert [(r.policy, r.scenario, r.lost, r.lost_at, r.failed) for r in recs] == [
        ("ctc", "s1", False, None, False), ("ctc", "s2", True, 1.25, False),
        ("smc", "s1", False, None, True)]
    assert recs[0].chatter == 0.1 and math.isnan(recs[2].itae_star)
    assert meta["what"] == "test" and meta["n_records"] == 3


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.pop("track"), r"records\.jsonl:2: record lacks the field 'track'"),
    (lambda d: d.update(lost="yes"), r"records\.jsonl:2: field 'lost' must be a JSON bool"),
    (lambda d: d.update(itae_star="0.1"),
     r"records\.jsonl:2: field 'itae_star' must be a finite number or null"),
    (lambda d: d.update(chatter=True), r"records\.jsonl:2: field 'chatter' must be a finite"),
    (lambda d: d.update(itae_star=None),
     r"records\.jsonl:2: field 'itae_star' is null but the run did not fail"),
    (lambda d: d.update(track="easy"), r"records\.jsonl:2: track must be one of"),
    (lambda d: d.update(lost_at=None), r"records\.jsonl:2: a lost run needs a finite lost_at"),
    (lambda d: d.update(colour="red"), r"records\.jsonl:2: record has unknown fields"),
])
def test_a_bad_line_is_named(tmp_path: Path, edit: object, match: str) -> None:
    folder = _folder(tmp_path)
    lines = (folder / "records.jsonl").read_text().splitlines()
    d = json.loads(lines[1])
    edit(d)  # type: ignore[operator]
    lines[1] = json.dumps(d)
    (folder / "records.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=match):
        read_records(folder)


def test_bad_json_and_an_empty_file_are_named(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    (folder / "records.jsonl").write_text("\n{not json\n")
    with pytest.raises(ValueError, match=r"records\.jsonl:2: not valid JSON"):
        read_records(folder)
    (folder / "records.jsonl").write_text("\n\n")
    with pytest.raises(ValueError, match=r"records\.jsonl: empty"):
        read_records(folder)
